#pragma once
// Text for projected panels: UTF-8 decoding, fonts rasterised with FreeType into a glyph atlas,
// word wrapping inside a width, and drawing into an RGBA image. Sizes here are in pixels of the
// panel image; sar::lesson chooses them from millimetres on the bench and the projector's real
// resolution there, so text is legible where it lands.
//
// No shaping (ligatures, right-to-left, Indic clusters): scripts that need it are not supported.
// Latin, Greek and Cyrillic are, with the default font (DejaVu Sans, fonts-dejavu-core).

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sar/assets/image.h"

namespace sar::text {

/// Decodes UTF-8. Invalid bytes become U+FFFD; `first_invalid` (if given) gets the byte offset of
/// the first one, or std::string::npos when the text is valid.
std::u32string DecodeUtf8(std::string_view utf8, size_t* first_invalid = nullptr);

/// The default regular and bold fonts (DejaVu Sans from the system). An InputError if missing.
std::string DefaultFontPath(bool bold = false);

/// One font face at one pixel size, with the glyphs it has rasterised packed into an atlas.
/// Not thread-safe: one Font per thread that draws.
class Font {
 public:
  /// Loads a TrueType/OpenType file; `pixel_height` is the em size in pixels. InputError (naming
  /// the file) when it cannot be read or is not a font.
  Font(const std::string& path, int pixel_height);
  ~Font();
  Font(const Font&) = delete;
  Font& operator=(const Font&) = delete;

  struct Glyph {
    int atlas_x = 0, atlas_y = 0;  ///< top-left of its bitmap in the atlas
    int width = 0, height = 0;     ///< bitmap size, pixels
    int left = 0, top = 0;         ///< bitmap offset from the pen: x right, y up from the baseline
    int advance = 0;               ///< pen advance, pixels
    bool missing = false;          ///< the font has no glyph for this code point (drawn as a box)
  };

  const std::string& path() const;
  int pixel_height() const;
  int ascender() const;     ///< pixels above the baseline
  int descender() const;    ///< pixels below the baseline (positive)
  int line_height() const;  ///< baseline to baseline
  /// Rasterises on first use; the reference stays valid for the life of the font.
  const Glyph& GetGlyph(char32_t code_point);
  /// Horizontal kerning between two code points, pixels.
  int Kerning(char32_t left, char32_t right);
  /// 8-bit coverage, atlas_width() x atlas_height(), row-major top first.
  const std::vector<uint8_t>& atlas() const;
  int atlas_width() const;
  int atlas_height() const;
  bool HasGlyph(char32_t code_point);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Width of a run of text in pixels (advances and kerning).
int TextWidth(Font& font, std::u32string_view line);

/// Breaks a paragraph into lines no wider than `width_px` at spaces; a word longer than a line is
/// broken between characters. Newlines inside the paragraph force a break.
std::vector<std::u32string> WrapText(Font& font, std::u32string_view paragraph, int width_px);

/// Draws one line with its baseline at y = `baseline` and its pen starting at x = `x` (pixels,
/// top-left origin), blending `color` (RGBA 0..1) over the image by glyph coverage.
void DrawText(Image& image, Font& font, std::u32string_view line, int x, int baseline, const Eigen::Vector4f& color);

/// A block of paragraphs laid out in a box: what fits, and whether everything did.
struct TextBox {
  int x = 0, y = 0, width = 0, height = 0;  ///< pixels, top-left origin
};
struct LayoutReport {
  int lines = 0;                         ///< lines drawn
  int lines_cut = 0;                     ///< lines that did not fit below the box (not drawn)
  int used_height = 0;                   ///< pixels from the box top to the last drawn line's descender
  std::vector<char32_t> missing_glyphs;  ///< code points the font lacks (each once)
};
/// Draws paragraphs (separated by blank lines in `text`) wrapped to the box, top-aligned, with
/// `paragraph_gap` extra line heights between paragraphs.
LayoutReport DrawParagraphs(Image& image,
                            Font& font,
                            std::string_view text,
                            const TextBox& box,
                            const Eigen::Vector4f& color,
                            double paragraph_gap = 0.5);

}  // namespace sar::text
