#include <ft2build.h>
#include FT_FREETYPE_H

#include <algorithm>
#include <filesystem>
#include <unordered_map>

#include "sar/core/error.h"
#include "sar/text/text.h"

namespace sar::text {

std::string DefaultFontPath(bool bold) {
  const std::string path = std::string(SAR_DEFAULT_FONT_DIR) + (bold ? "/DejaVuSans-Bold.ttf" : "/DejaVuSans.ttf");
  if (!std::filesystem::exists(path)) {
    throw InputError({path, 0, 0, ""}, "the default font is missing: install fonts-dejavu-core (./setup.sh does)");
  }
  return path;
}

struct Font::Impl {
  std::string path;
  int pixel_height = 0;
  FT_Library library = nullptr;
  FT_Face face = nullptr;
  std::unordered_map<char32_t, Glyph> glyphs;
  // Shelf packing: glyphs left to right in rows ("shelves") as tall as their tallest glyph.
  int atlas_w = 512, atlas_h = 0;
  std::vector<uint8_t> atlas;
  int shelf_x = 0, shelf_y = 0, shelf_h = 0;

  ~Impl() {
    if (face) FT_Done_Face(face);
    if (library) FT_Done_FreeType(library);
  }

  void EnsureHeight(int h) {
    if (h <= atlas_h) return;
    int nh = std::max(atlas_h, 64);
    while (nh < h) nh *= 2;
    atlas.resize(static_cast<size_t>(atlas_w) * nh, 0);
    atlas_h = nh;
  }

  // Reserves a w x h rectangle, returns its top-left.
  std::pair<int, int> Pack(int w, int h) {
    constexpr int kPad = 1;  // so linear sampling of the atlas never bleeds
    if (shelf_x + w + kPad > atlas_w) {
      shelf_y += shelf_h + kPad;
      shelf_x = 0;
      shelf_h = 0;
    }
    const std::pair<int, int> at{shelf_x, shelf_y};
    shelf_x += w + kPad;
    shelf_h = std::max(shelf_h, h);
    EnsureHeight(shelf_y + shelf_h + kPad);
    return at;
  }
};

Font::Font(const std::string& path, int pixel_height) : impl_(std::make_unique<Impl>()) {
  SAR_CHECK_MSG(pixel_height >= 4 && pixel_height <= 1024, "pixel_height " << pixel_height);
  Impl& f = *impl_;
  f.path = path;
  f.pixel_height = pixel_height;
  if (FT_Init_FreeType(&f.library) != 0) throw InputError({path, 0, 0, ""}, "FreeType failed to initialise");
  if (!std::filesystem::exists(path)) throw InputError({path, 0, 0, ""}, "font file not found");
  if (FT_New_Face(f.library, path.c_str(), 0, &f.face) != 0) {
    throw InputError({path, 0, 0, ""}, "not a font FreeType can read (TrueType, OpenType, ...)");
  }
  if (!FT_IS_SCALABLE(f.face)) throw InputError({path, 0, 0, ""}, "not a scalable (outline) font");
  FT_Set_Pixel_Sizes(f.face, 0, static_cast<FT_UInt>(pixel_height));
  f.EnsureHeight(64);
}

Font::~Font() = default;

const std::string& Font::path() const { return impl_->path; }
int Font::pixel_height() const { return impl_->pixel_height; }
int Font::ascender() const { return static_cast<int>((impl_->face->size->metrics.ascender + 63) >> 6); }
int Font::descender() const { return static_cast<int>((-impl_->face->size->metrics.descender + 63) >> 6); }
int Font::line_height() const { return static_cast<int>((impl_->face->size->metrics.height + 32) >> 6); }
const std::vector<uint8_t>& Font::atlas() const { return impl_->atlas; }
int Font::atlas_width() const { return impl_->atlas_w; }
int Font::atlas_height() const { return impl_->atlas_h; }

bool Font::HasGlyph(char32_t cp) { return FT_Get_Char_Index(impl_->face, cp) != 0; }

const Font::Glyph& Font::GetGlyph(char32_t cp) {
  Impl& f = *impl_;
  if (auto it = f.glyphs.find(cp); it != f.glyphs.end()) return it->second;
  Glyph g;
  const FT_UInt index = FT_Get_Char_Index(f.face, cp);
  g.missing = index == 0 && cp != U' ' && cp != U'\t';
  // Index 0 is the font's "missing glyph" (usually a box), which is what we want to show.
  if (FT_Load_Glyph(f.face, index, FT_LOAD_RENDER | FT_LOAD_TARGET_LIGHT) == 0) {
    const FT_GlyphSlot slot = f.face->glyph;
    const FT_Bitmap& bm = slot->bitmap;
    g.width = static_cast<int>(bm.width);
    g.height = static_cast<int>(bm.rows);
    g.left = slot->bitmap_left;
    g.top = slot->bitmap_top;
    g.advance = static_cast<int>((slot->advance.x + 32) >> 6);
    if (g.width > 0 && g.height > 0 && bm.pixel_mode == FT_PIXEL_MODE_GRAY) {
      SAR_CHECK_MSG(g.width < f.atlas_w, "glyph wider than the atlas: " << g.width);
      std::tie(g.atlas_x, g.atlas_y) = f.Pack(g.width, g.height);
      for (int y = 0; y < g.height; ++y) {
        const uint8_t* src = bm.buffer + static_cast<ptrdiff_t>(y) * bm.pitch;
        std::copy(src, src + g.width, &f.atlas[static_cast<size_t>(g.atlas_y + y) * f.atlas_w + g.atlas_x]);
      }
    } else {
      g.width = g.height = 0;
    }
  }
  return f.glyphs.emplace(cp, g).first->second;
}

int Font::Kerning(char32_t left, char32_t right) {
  Impl& f = *impl_;
  if (!FT_HAS_KERNING(f.face)) return 0;
  FT_Vector delta{};
  FT_Get_Kerning(f.face, FT_Get_Char_Index(f.face, left), FT_Get_Char_Index(f.face, right), FT_KERNING_DEFAULT, &delta);
  return static_cast<int>(delta.x >> 6);
}

}  // namespace sar::text
