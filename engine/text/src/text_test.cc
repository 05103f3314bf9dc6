#include "sar/text/text.h"

#include <gtest/gtest.h>

#include "sar/core/error.h"

namespace sar::text {
namespace {

TEST(Utf8, DecodesAndFlagsInvalidBytes) {
  size_t bad = 0;
  EXPECT_EQ(DecodeUtf8("Zahnrad ü Ж Ω €", &bad), U"Zahnrad ü Ж Ω €");
  EXPECT_EQ(bad, std::string::npos);
  EXPECT_EQ(DecodeUtf8("\xF0\x9F\x94\xA7"), U"\U0001F527");  // 4-byte sequence
  EXPECT_EQ(DecodeUtf8("ab\xFFz", &bad), U"ab\uFFFDz");
  EXPECT_EQ(bad, 2u);
  EXPECT_EQ(DecodeUtf8("\xC0\xAF", &bad)[0], U'\uFFFD');  // overlong '/'
  EXPECT_EQ(DecodeUtf8("\xED\xA0\x80")[0], U'\uFFFD');    // a surrogate
  EXPECT_EQ(DecodeUtf8("x\xE2\x82", &bad), U"x\uFFFD");   // truncated at the end
  EXPECT_EQ(bad, 1u);
}

TEST(Font, RasterisesLatinGreekCyrillicAndReportsMissingGlyphs) {
  Font font(DefaultFontPath(), 32);
  EXPECT_GT(font.line_height(), 32);
  EXPECT_GT(font.ascender(), 20);
  for (char32_t cp : {U'A', U'ü', U'Ж', U'Ω', U'ß'}) {
    const Font::Glyph& g = font.GetGlyph(cp);
    EXPECT_FALSE(g.missing) << static_cast<uint32_t>(cp);
    EXPECT_GT(g.width * g.height, 50) << static_cast<uint32_t>(cp);
    EXPECT_GT(g.advance, 10);
  }
  EXPECT_TRUE(font.GetGlyph(U'\u4E2D').missing);  // CJK is not in DejaVu Sans
  // The atlas holds the coverage of each glyph: 'A' has ink.
  const Font::Glyph& a = font.GetGlyph(U'A');
  int ink = 0;
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) ink += font.atlas()[(a.atlas_y + y) * font.atlas_width() + a.atlas_x + x] > 128;
  }
  EXPECT_GT(ink, 40);
}

TEST(Font, BadFontFilesAreInputErrors) {
  EXPECT_THROW(Font("/nonexistent/font.ttf", 20), InputError);
  EXPECT_THROW(Font("/etc/hostname", 20), InputError);
}

TEST(WrapText, LinesFitTheWidthAndKeepEveryWord) {
  Font font(DefaultFontPath(), 24);
  const std::u32string text =
      U"Setzen Sie die Welle mit dem Lager in die Bohrung des Gehäuses ein und drücken Sie sie bis zum Anschlag.";
  for (int width : {120, 250, 600}) {
    const auto lines = WrapText(font, text, width);
    std::u32string joined;
    for (const auto& l : lines) {
      EXPECT_LE(TextWidth(font, l), width) << width;
      if (!joined.empty()) joined += U' ';
      joined += l;
    }
    EXPECT_EQ(joined, text) << width;
  }
  // A word wider than the line is broken between characters, never dropped.
  const auto lines = WrapText(font, U"Zahnradgetriebegehäusedeckel", 80);
  EXPECT_GT(lines.size(), 2u);
  std::u32string joined;
  for (const auto& l : lines) {
    joined += l;
    EXPECT_LE(TextWidth(font, l), 80);
  }
  EXPECT_EQ(joined, U"Zahnradgetriebegehäusedeckel");
}

TEST(DrawParagraphs, DrawsInsideTheBoxAndCountsWhatIsCut) {
  Font font(DefaultFontPath(), 20);
  Image img(300, 200);
  const TextBox box{20, 30, 200, 100};
  const LayoutReport r = DrawParagraphs(img,
                                        font,
                                        "First paragraph with several words in it.\n\nSecond one, longer, so that it "
                                        "certainly wraps and some of it falls below the box and is cut.",
                                        box,
                                        {1, 1, 1, 1});
  EXPECT_GT(r.lines, 2);
  EXPECT_GT(r.lines_cut, 0);
  EXPECT_LE(r.used_height, box.height);
  int inside = 0, outside = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const bool in = x >= box.x - 2 && x < box.x + box.width + 2 && y >= box.y && y < box.y + box.height;
      if (img.at(x, y)[0] > 0) ++(in ? inside : outside);
    }
  }
  EXPECT_GT(inside, 500);
  EXPECT_EQ(outside, 0);
  const LayoutReport cjk = DrawParagraphs(img, font, "中文", box, {1, 1, 1, 1});
  EXPECT_EQ(cjk.missing_glyphs.size(), 2u);
}

}  // namespace
}  // namespace sar::text
