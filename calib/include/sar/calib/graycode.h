#pragma once
// Complementary gray-code structured light: the patterns a projector shows, and the decoding of
// what a camera saw into, for each camera pixel, the projector column and row that lit it.

#include <cstdint>
#include <string>
#include <vector>

#include "sar/assets/image.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::calib {

/// The pattern sequence for a projector of width x height pixels: all white, all black, then for
/// every bit of the column code (most significant first) the pattern and its inverse, then the
/// same for rows. 2 + 2 (ceil(log2 W) + ceil(log2 H)) images: 42 for 1024x768, 44 for 1280x800.
struct GrayCodePatterns {
  int width = 0, height = 0;
  int column_bits = 0, row_bits = 0;

  static GrayCodePatterns For(int width, int height);
  size_t Count() const { return 2 + 2 * static_cast<size_t>(column_bits + row_bits); }
  /// Pattern `index` (0 white, 1 black, 2 + 2k + {0: pattern, 1: inverse} for bit k).
  Image Pattern(size_t index) const;
  std::vector<Image> All() const;
};

struct DecodeOptions {
  int min_contrast = 20;  ///< white - black, 8-bit levels: less is shadow or off the projector
  int min_direct = 6;     ///< direct light below this (8-bit levels): no reliable bit
  /// A coarse bit is weak when |pattern - inverse| < this x (white - black). A camera pixel on a
  /// stripe edge is weak in exactly one bit of a gray code (either value is +-1 projector pixel);
  /// noise is weak in many. More than one weak coarse bit per axis: the pixel is unknown. The
  /// finest `high_frequency_bits` are not counted (cameras rarely resolve them).
  double weak_bit_ratio = 0.5;
  int high_frequency_bits = 3;   ///< finest bits of each code used for direct/global separation
  double projector_black = 0.0;  ///< projector black level relative to white (b in Nayar et al.), 0..1
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<DecodeOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// For each camera pixel, the projector column and row whose light it saw; -1 where unknown.
struct DecodedMaps {
  int width = 0, height = 0;
  std::vector<int32_t> column, row;
  std::vector<uint8_t> direct, global;  ///< separated light, 8-bit levels (for looking at)
  size_t DecodedCount() const;
  /// Colour pictures for people: columns as hue, rows as hue, unknown black.
  Image ColumnPicture(int projector_width) const;
  Image RowPicture(int projector_height) const;
};

/// Decodes captures of GrayCodePatterns (same order, same size; the red channel is used).
/// Per bit, the rule of Xu and Aliaga as used by Moreno and Taubin: with direct light Ld and
/// global light Lg estimated from the high-frequency patterns (after subtracting the all-black
/// capture, which holds the ambient light), a bit is 1 if p > p' where direct light dominates,
/// else only when the values are unambiguous; otherwise the pixel is unknown.
/// Throws InputError if the captures do not fit the patterns (count, size) or are all dark or
/// saturated.
DecodedMaps DecodeGrayCode(const GrayCodePatterns& patterns,
                           const std::vector<Image>& captures,
                           const DecodeOptions& options = {});

}  // namespace sar::calib
