#include "sar/assets/image.h"

#include <gtest/gtest.h>

#include <fstream>

#include "sar/core/error.h"
#include "test_support.h"

namespace sar {
namespace {

TEST(Image, PngRoundTrip) {
  Image img(7, 5);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 7; ++x) {
      uint8_t* p = img.at(x, y);
      p[0] = static_cast<uint8_t>(x * 30), p[1] = static_cast<uint8_t>(y * 50), p[2] = 7, p[3] = 255;
    }
  const std::string path = test::OutputDir() + "/roundtrip.png";
  SavePng(path, img);
  const Image back = LoadImage(path);
  ASSERT_EQ(back.width, 7);
  ASSERT_EQ(back.height, 5);
  EXPECT_EQ(back.rgba, img.rgba);
}

TEST(Image, RealFileAndCorruptFile) {
  // A PNG written by another tool (the Khronos sample texture).
  const Image logo = LoadImage(test::AssimpModel("glTF2/BoxTextured-glTF/CesiumLogoFlat.png"));
  EXPECT_EQ(logo.width, 211);
  EXPECT_EQ(logo.height, 211);
  const std::string bad = test::OutputDir() + "/corrupt.png";
  std::ofstream(bad) << "\x89PNG\r\n\x1a\nnot really";
  EXPECT_THROW(LoadImage(bad), InputError);
  EXPECT_THROW(LoadImage(test::OutputDir() + "/missing.png"), InputError);
}

}  // namespace
}  // namespace sar
