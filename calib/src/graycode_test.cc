#include "sar/calib/graycode.h"

#include <gtest/gtest.h>

#include "sar/core/error.h"

namespace sar {
namespace {

TEST(GrayCode, PatternCounts) {
  EXPECT_EQ(GrayCodePatterns::For(1024, 768).Count(), 42u);  // the seed system's 42
  EXPECT_EQ(GrayCodePatterns::For(1280, 800).Count(), 44u);
  EXPECT_EQ(GrayCodePatterns::For(1920, 1080).Count(), 46u);  // every bit kept
}

TEST(GrayCode, NeighbouringColumnsDifferInOneBitAndPatternsAreComplementary) {
  const GrayCodePatterns g = GrayCodePatterns::For(100, 60);
  const std::vector<Image> all = g.All();
  for (int x = 1; x < 100; ++x) {
    int differ = 0;
    for (int k = 0; k < g.column_bits; ++k) differ += all[2 + 2 * k].at(x, 0)[0] != all[2 + 2 * k].at(x - 1, 0)[0];
    EXPECT_EQ(differ, 1) << "columns " << x - 1 << " and " << x;
  }
  for (size_t i = 2; i < all.size(); i += 2) EXPECT_EQ(all[i].at(37, 21)[0] + all[i + 1].at(37, 21)[0], 255);
}

TEST(GrayCode, IdentityCaptureDecodesEveryPixel) {
  // A camera that sees the projector image pixel for pixel, with a little ambient light.
  const GrayCodePatterns g = GrayCodePatterns::For(200, 120);
  std::vector<Image> captures = g.All();
  for (Image& c : captures)
    for (size_t i = 0; i < c.rgba.size(); i += 4) c.rgba[i] = static_cast<uint8_t>(20 + c.rgba[i] * 0.8);
  const DecodedMaps m = DecodeGrayCode(g, captures);
  ASSERT_EQ(m.DecodedCount(), 200u * 120u);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 200; ++x) {
      ASSERT_EQ(m.column[y * 200 + x], x);
      ASSERT_EQ(m.row[y * 200 + x], y);
    }
}

TEST(GrayCode, BadCapturesAreClearErrors) {
  const GrayCodePatterns g = GrayCodePatterns::For(64, 32);
  std::vector<Image> captures = g.All();
  captures.pop_back();
  EXPECT_THROW(DecodeGrayCode(g, captures), InputError);  // one missing
  captures = g.All();
  captures[5] = Image(10, 10);
  EXPECT_THROW(DecodeGrayCode(g, captures), InputError);  // wrong size
  std::vector<Image> dark(g.Count(), Image(64, 32));
  try {
    DecodeGrayCode(g, dark);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("black"), std::string::npos);
  }
  std::vector<Image> white(g.Count(), Image(64, 32));
  for (Image& w : white) std::fill(w.rgba.begin(), w.rgba.end(), 255);
  try {
    DecodeGrayCode(g, white);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("saturated"), std::string::npos);
  }
}

}  // namespace
}  // namespace sar
