#include <algorithm>
#include <cmath>

#include "sar/core/error.h"
#include "sar/text/text.h"

namespace sar::text {

int TextWidth(Font& font, std::u32string_view line) {
  int w = 0;
  for (size_t i = 0; i < line.size(); ++i) {
    if (i > 0) w += font.Kerning(line[i - 1], line[i]);
    w += font.GetGlyph(line[i]).advance;
  }
  return w;
}

namespace {

// Strips spaces at both ends.
std::u32string_view Trim(std::u32string_view s) {
  while (!s.empty() && (s.front() == U' ' || s.front() == U'\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == U' ' || s.back() == U'\t' || s.back() == U'\r')) s.remove_suffix(1);
  return s;
}

void WrapOneLine(Font& font, std::u32string_view text, int width_px, std::vector<std::u32string>* out) {
  std::u32string line;
  size_t i = 0;
  while (i < text.size()) {
    // Next word and the spaces before it.
    size_t j = i;
    while (j < text.size() && text[j] == U' ') ++j;
    size_t k = j;
    while (k < text.size() && text[k] != U' ') ++k;
    const std::u32string_view word = text.substr(j, k - j);
    std::u32string candidate = line;
    if (!candidate.empty()) candidate += U' ';
    candidate += word;
    if (line.empty() || TextWidth(font, candidate) <= width_px) {
      line = std::move(candidate);
    } else {
      out->push_back(line);
      line = std::u32string(word);
    }
    // A word wider than the line: break it between characters.
    while (TextWidth(font, line) > width_px && line.size() > 1) {
      size_t n = line.size() - 1;
      while (n > 1 && TextWidth(font, std::u32string_view(line).substr(0, n)) > width_px) --n;
      out->push_back(line.substr(0, n));
      line.erase(0, n);
    }
    i = k;
  }
  if (!line.empty()) out->push_back(line);
}

}  // namespace

std::vector<std::u32string> WrapText(Font& font, std::u32string_view paragraph, int width_px) {
  SAR_CHECK_MSG(width_px > 0, "width_px " << width_px);
  std::vector<std::u32string> lines;
  size_t start = 0;
  while (start <= paragraph.size()) {
    size_t end = paragraph.find(U'\n', start);
    if (end == std::u32string_view::npos) end = paragraph.size();
    const std::u32string_view one = Trim(paragraph.substr(start, end - start));
    if (!one.empty()) WrapOneLine(font, one, width_px, &lines);
    start = end + 1;
  }
  return lines;
}

void DrawText(Image& image, Font& font, std::u32string_view line, int x, int baseline, const Eigen::Vector4f& color) {
  int pen = x;
  for (size_t i = 0; i < line.size(); ++i) {
    if (i > 0) pen += font.Kerning(line[i - 1], line[i]);
    const Font::Glyph& g = font.GetGlyph(line[i]);
    const std::vector<uint8_t>& atlas = font.atlas();  // after GetGlyph: it may have grown
    const int aw = font.atlas_width();
    for (int gy = 0; gy < g.height; ++gy) {
      const int y = baseline - g.top + gy;
      if (y < 0 || y >= image.height) continue;
      for (int gx = 0; gx < g.width; ++gx) {
        const int px = pen + g.left + gx;
        if (px < 0 || px >= image.width) continue;
        const float a = color[3] * atlas[static_cast<size_t>(g.atlas_y + gy) * aw + g.atlas_x + gx] / 255.0f;
        if (a <= 0) continue;
        uint8_t* d = image.at(px, y);
        for (int c = 0; c < 3; ++c) {
          d[c] = static_cast<uint8_t>(std::lround(d[c] * (1 - a) + 255.0f * color[c] * a));
        }
        d[3] = static_cast<uint8_t>(std::lround(d[3] * (1 - a) + 255.0f * a));
      }
    }
    pen += g.advance;
  }
}

LayoutReport DrawParagraphs(Image& image,
                            Font& font,
                            std::string_view text,
                            const TextBox& box,
                            const Eigen::Vector4f& color,
                            double paragraph_gap) {
  LayoutReport report;
  const std::u32string all = DecodeUtf8(text);
  // Paragraphs: separated by one or more blank lines.
  std::vector<std::u32string> paragraphs;
  std::u32string current;
  size_t start = 0;
  while (start <= all.size()) {
    size_t end = all.find(U'\n', start);
    if (end == std::u32string::npos) end = all.size();
    const std::u32string_view line = Trim(std::u32string_view(all).substr(start, end - start));
    if (line.empty()) {
      if (!current.empty()) paragraphs.push_back(current), current.clear();
    } else {
      if (!current.empty()) current += U'\n';
      current += line;
    }
    start = end + 1;
  }
  if (!current.empty()) paragraphs.push_back(current);

  for (char32_t cp : all) {
    if (cp >= 0x20 && cp != U' ' && !font.HasGlyph(cp) &&
        std::find(report.missing_glyphs.begin(), report.missing_glyphs.end(), cp) == report.missing_glyphs.end()) {
      report.missing_glyphs.push_back(cp);
    }
  }

  double y = box.y;  // top of the current line
  bool first = true;
  for (const std::u32string& p : paragraphs) {
    if (!first) y += paragraph_gap * font.line_height();
    first = false;
    // A paragraph's own newlines are line breaks; wrap each piece.
    for (const std::u32string& line : WrapText(font, p, box.width)) {
      const int baseline = static_cast<int>(std::lround(y)) + font.ascender();
      if (baseline + font.descender() > box.y + box.height) {
        ++report.lines_cut;
        continue;
      }
      DrawText(image, font, line, box.x, baseline, color);
      ++report.lines;
      report.used_height = baseline + font.descender() - box.y;
      y += font.line_height();
    }
  }
  return report;
}

}  // namespace sar::text
