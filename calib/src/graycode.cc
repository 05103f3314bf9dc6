#include "sar/calib/graycode.h"

#include <algorithm>
#include <cmath>

#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar::calib {

GrayCodePatterns GrayCodePatterns::For(int width, int height) {
  SAR_CHECK_MSG(width > 1 && height > 1, "projector " << width << "x" << height);
  GrayCodePatterns p;
  p.width = width;
  p.height = height;
  while ((1 << p.column_bits) < width) ++p.column_bits;
  while ((1 << p.row_bits) < height) ++p.row_bits;
  return p;
}

Image GrayCodePatterns::Pattern(size_t index) const {
  SAR_CHECK_MSG(index < Count(), "pattern " << index << " of " << Count());
  Image img(width, height);
  if (index <= 1) {
    std::fill(img.rgba.begin(), img.rgba.end(), index == 0 ? 255 : 0);
    for (size_t i = 3; i < img.rgba.size(); i += 4) img.rgba[i] = 255;
    return img;
  }
  const size_t k = (index - 2) / 2;
  const bool inverse = (index - 2) % 2 == 1;
  const bool columns = k < static_cast<size_t>(column_bits);
  const int bit = columns ? column_bits - 1 - static_cast<int>(k) : row_bits - 1 - static_cast<int>(k - column_bits);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int c = columns ? x : y;
      const bool on = (((c ^ (c >> 1)) >> bit) & 1) != inverse;
      uint8_t* p = img.at(x, y);
      p[0] = p[1] = p[2] = on ? 255 : 0;
      p[3] = 255;
    }
  }
  return img;
}

std::vector<Image> GrayCodePatterns::All() const {
  std::vector<Image> all;
  for (size_t i = 0; i < Count(); ++i) all.push_back(Pattern(i));
  return all;
}

const OptionTable<DecodeOptions>& DecodeOptions::Table() {
  using O = DecodeOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("min_contrast", &O::min_contrast, Range::AtLeast(0))
                                          .Add("min_direct", &O::min_direct, Range::AtLeast(0))
                                          .Add("weak_bit_ratio", &O::weak_bit_ratio, Range{0, 1, false, true})
                                          .Add("high_frequency_bits", &O::high_frequency_bits, Range::AtLeast(1))
                                          .Add("projector_black", &O::projector_black, Range{0, 1, false, true});
  return table;
}
bool DecodeOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void DecodeOptions::Check() const { Table().Check(*this); }

size_t DecodedMaps::DecodedCount() const {
  size_t n = 0;
  for (size_t i = 0; i < column.size(); ++i) n += column[i] >= 0 && row[i] >= 0;
  return n;
}

namespace {

Image HuePicture(const std::vector<int32_t>& v, int w, int h, int range) {
  Image img(w, h);
  for (size_t i = 0; i < v.size(); ++i) {
    uint8_t* p = &img.rgba[i * 4];
    p[3] = 255;
    if (v[i] < 0) continue;
    const double hue = 6.0 * v[i] / std::max(1, range);
    const int sector = static_cast<int>(hue) % 6;
    const double f = hue - std::floor(hue);
    const double rgb[6][3] = {{1, f, 0}, {1 - f, 1, 0}, {0, 1, f}, {0, 1 - f, 1}, {f, 0, 1}, {1, 0, 1 - f}};
    for (int c = 0; c < 3; ++c) p[c] = static_cast<uint8_t>(255 * rgb[sector][c]);
  }
  return img;
}

}  // namespace

Image DecodedMaps::ColumnPicture(int projector_width) const {
  return HuePicture(column, width, height, projector_width);
}
Image DecodedMaps::RowPicture(int projector_height) const { return HuePicture(row, width, height, projector_height); }

DecodedMaps DecodeGrayCode(const GrayCodePatterns& patterns,
                           const std::vector<Image>& captures,
                           const DecodeOptions& options) {
  options.Check();
  if (captures.size() != patterns.Count()) {
    throw InputError({"", 0, 0, "captures"},
                     "expected " + std::to_string(patterns.Count()) + " captures for a " +
                         std::to_string(patterns.width) + "x" + std::to_string(patterns.height) + " projector, got " +
                         std::to_string(captures.size()));
  }
  const int w = captures[0].width, h = captures[0].height;
  for (size_t i = 0; i < captures.size(); ++i) {
    if (captures[i].width != w || captures[i].height != h) {
      throw InputError({"", 0, 0, "captures"},
                       "capture " + std::to_string(i) + " is " + std::to_string(captures[i].width) + "x" +
                           std::to_string(captures[i].height) + ", capture 0 is " + std::to_string(w) + "x" +
                           std::to_string(h));
    }
  }
  const size_t n = static_cast<size_t>(w) * h;
  auto value = [&](size_t image, size_t pixel) { return static_cast<int>(captures[image].rgba[pixel * 4]); };
  DecodedMaps m;
  m.width = w;
  m.height = h;
  m.column.assign(n, -1);
  m.row.assign(n, -1);
  m.direct.assign(n, 0);
  m.global.assign(n, 0);
  size_t bright = 0, saturated = 0;
  const double b = options.projector_black;
  const int hf = std::min(options.high_frequency_bits, std::min(patterns.column_bits, patterns.row_bits));
  for (size_t i = 0; i < n; ++i) {
    const int white = value(0, i), black = value(1, i);
    saturated += white >= 254 && black >= 254;
    if (white - black < options.min_contrast) continue;
    ++bright;
    // Direct and global light from the finest patterns (Nayar et al. 2006): under a pattern that
    // lights half the scene at high frequency, max = Ld + Lg / 2, min = Lg / 2 (for b = 0).
    // Light that is not the projector's (ambient, the camera's black level) is in every capture,
    // the all-black one included: it is subtracted first, or it would count as global light.
    int lmax = 0, lmin = 255;
    for (int k = 0; k < hf; ++k) {
      for (int code : {patterns.column_bits - 1 - k, patterns.column_bits + patterns.row_bits - 1 - k}) {
        for (int inv = 0; inv < 2; ++inv) {
          const int v = value(2 + 2 * static_cast<size_t>(code) + inv, i) - black;
          lmax = std::max(lmax, v);
          lmin = std::min(lmin, v);
        }
      }
    }
    lmin = std::max(lmin, 0);
    const double ld = (lmax - lmin) / (1 - b), lg = 2 * (lmin - b * lmax) / (1 - b * b);
    m.direct[i] = static_cast<uint8_t>(std::clamp(ld, 0.0, 255.0));
    m.global[i] = static_cast<uint8_t>(std::clamp(lg, 0.0, 255.0));
    if (ld < options.min_direct) continue;
    int codes[2] = {0, 0};
    bool ok = true;
    for (int axis = 0; axis < 2 && ok; ++axis) {
      const int bits = axis == 0 ? patterns.column_bits : patterns.row_bits;
      const int first = axis == 0 ? 0 : patterns.column_bits;
      int gray = 0, weak = 0;
      const double weak_below = options.weak_bit_ratio * (white - black);
      for (int k = 0; k < bits && ok; ++k) {
        const int p = value(2 + 2 * static_cast<size_t>(first + k), i) - black;
        const int q = value(3 + 2 * static_cast<size_t>(first + k), i) - black;
        int bit;
        if (k < bits - hf && std::abs(p - q) < weak_below && ++weak > 1) {
          ok = false;
          break;
        }
        if (ld > lg)
          bit = p > q;
        else if (p <= ld && q >= lg)
          bit = 0;
        else if (p >= lg && q <= ld)
          bit = 1;
        else {
          ok = false;
          break;
        }
        gray = (gray << 1) | bit;
      }
      // Gray to binary.
      int code = gray;
      for (int shift = 1; shift < bits; shift <<= 1) code ^= code >> shift;
      codes[axis] = code;
    }
    if (!ok || codes[0] >= patterns.width || codes[1] >= patterns.height) continue;
    m.column[i] = codes[0];
    m.row[i] = codes[1];
  }
  if (bright == 0) {
    throw InputError({"", 0, 0, "captures"},
                     saturated > n / 2 ? "the captures are saturated: lower the camera's exposure or gain"
                                       : "the captures are black (white and black images look the same): "
                                         "is the projector on and pointed at the board, the exposure long enough?");
  }
  return m;
}

}  // namespace sar::calib
