#include "sar/calib/graycode.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "sar/calib/calibrate.h"
#include "sar/calib/capture_io.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "test_support.h"

namespace sar::calib {
namespace {

TEST(CameraCalibration, RealPhotographsOfAChessboard) {
  // OpenCV's sample photographs (a real camera, 640x480, 9x6 inner corners), from Debian's
  // opencv-doc. Its left_intrinsics.yml (fixed aspect ratio, k3 free) has fx = fy = 535.9,
  // cx = 342.3, cy = 235.6, RMS 0.39 px; the tutorial's free fit gives fx = 536.1, fy = 536.0.
  std::vector<Image> photos;
  for (int i : {1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14}) {  // left10 is missing from the set
    const std::string path =
        "/usr/share/doc/opencv-doc/examples/data/left" + std::string(i < 10 ? "0" : "") + std::to_string(i) + ".jpg";
    ASSERT_TRUE(std::filesystem::exists(path)) << path << " missing: run ./setup.sh (package opencv-doc)";
    photos.push_back(LoadImage(path));
  }
  const CameraCalibrationResult c = CalibrateCamera(photos, {9, 6, 0.025});
  std::cout << "[ figures  ] real photographs: RMS " << c.rms_px << " px, fx " << c.intrinsics.fx << " fy "
            << c.intrinsics.fy << " cx " << c.intrinsics.cx << " cy " << c.intrinsics.cy << "\n";
  EXPECT_LT(c.rms_px, 0.5);
  EXPECT_NEAR(c.intrinsics.fx, 536.1, 536.1 * 0.02);
  EXPECT_NEAR(c.intrinsics.fy, 536.0, 536.0 * 0.02);
  EXPECT_NEAR(c.intrinsics.cx, 342.4, 8.0);
  EXPECT_NEAR(c.intrinsics.cy, 235.5, 8.0);
}

TEST(CaptureOnDisk, MissingOrWrongSizedImagesNameTheFile) {
  const std::string folder = test::OutputDir() + "/capture_errors";
  std::filesystem::remove_all(folder);
  const GrayCodePatterns g = GrayCodePatterns::For(64, 32);
  std::vector<Image> captures = g.All();
  for (Image& c : captures)
    for (size_t i = 0; i < c.rgba.size(); i += 4) c.rgba[i] = static_cast<uint8_t>(20 + c.rgba[i] * 0.8);
  SavePoseCapture(folder, "pose_00", captures);
  CaptureInfo info{64, 32, {9, 6, 0.03}, {"pose_00"}};
  SaveCaptureInfo(folder, info);
  const CaptureInfo back = LoadCaptureInfo(folder);
  ASSERT_EQ(back.poses.size(), 1u);
  EXPECT_EQ(LoadAndDecode(folder, back)[0].decoded.DecodedCount(), 64u * 32u);  // the round trip decodes
  std::filesystem::remove(folder + "/pose_00/pattern_07.png");
  try {
    LoadAndDecode(folder, back);
    FAIL() << "a missing image went unnoticed";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pattern_07.png"), std::string::npos) << e.what();
  }
  SavePoseCapture(folder, "pose_00", captures);
  SavePng(folder + "/pose_00/pattern_09.png", Image(30, 30));
  try {
    LoadAndDecode(folder, back);
    FAIL() << "a wrong-sized image went unnoticed";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pattern_09.png: image is 30x30"), std::string::npos) << e.what();
  }
}

TEST(CaptureOnDisk, WhereTheFirstBoardLayComesBackAndABadOneIsRefused) {
  const std::string folder = test::OutputDir() + "/capture_first_board";
  std::filesystem::remove_all(folder);
  CaptureInfo info{64, 32, {9, 6, 0.03}, {"pose_00"}};
  info.workbench_from_first_board =
      Pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())), {-0.12, 0.175, 0.0003});
  SaveCaptureInfo(folder, info);
  const CaptureInfo back = LoadCaptureInfo(folder);
  EXPECT_LT((back.workbench_from_first_board.Matrix() - info.workbench_from_first_board.Matrix()).norm(), 1e-12);
  // Hand-edited into something that is not a rigid transform: named, not used.
  std::string text = ReadFile(folder + "/capture.yml");
  const size_t at = text.find("workbench_from_first_board");
  ASSERT_NE(at, std::string::npos);
  text = text.substr(0, at) +
         "workbench_from_first_board: !!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: d\n"
         "   data: [ 2., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1. ]\n";
  WriteFileAtomically(folder + "/capture.yml", text);
  try {
    LoadCaptureInfo(folder);
    FAIL() << "a scaled first-board pose went unnoticed";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().key, "workbench_from_first_board") << e.what();
  }
}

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
}  // namespace sar::calib
