#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>

#include "sar/core/error.h"
#include "sar/sensing/frames.h"
#include "test_support.h"

namespace sar {
namespace {

PinholeCamera Kinect() {
  PinholeCamera k;
  k.width = 64, k.height = 48, k.fx = k.fy = 58, k.cx = 31.5, k.cy = 23.5;
  return k;
}

TEST(Sensing, PointCloudUnprojectsDepth) {
  DepthFrame f;
  f.intrinsics = Kinect();
  f.width = 64, f.height = 48;
  f.depth_mm.assign(64 * 48, 0);
  f.depth_mm[10 * 64 + 20] = 1250;
  const PointCloud c = ToPointCloud(f);
  ASSERT_EQ(c.points.size(), 64u * 48u);
  const Eigen::Vector3f p = c.points[10 * 64 + 20];
  EXPECT_NEAR(p.z(), 1.25f, 1e-6f);
  EXPECT_NEAR(p.x(), (20 - 31.5f) / 58 * 1.25f, 1e-6f);
  EXPECT_NEAR(p.y(), (10 - 23.5f) / 58 * 1.25f, 1e-6f);
  EXPECT_TRUE(std::isnan(c.points[0].x())) << "no reading -> NaN";
}

TEST(Sensing, StillFramesPoolToTheirMeanAndWhatMovedReadsAsTheNewest) {
  // Eight frames of a plate 4 mm over a bench at 1200 mm, read in 4 mm disparity steps dithered
  // by 2.5 mm of noise: one frame cannot tell the plate from the bench, their mean can.
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 2.5);
  std::vector<DepthFrame> frames(8);
  for (size_t k = 0; k < frames.size(); ++k) {
    DepthFrame& f = frames[k];
    f.intrinsics = Kinect();
    f.width = 64, f.height = 48, f.index = k, f.timestamp_s = k / 30.0;
    f.depth_mm.assign(64 * 48, 0);
    for (int i = 0; i < 64 * 48; ++i) {
      const double z = (i % 64 < 32 ? 1196.0 : 1200.0) + noise(rng);
      f.depth_mm[static_cast<size_t>(i)] = static_cast<uint16_t>(4 * std::lround(z / 4));
    }
    f.depth_mm[0] = k % 2 ? 0 : 1000;    // reads in half of them
    f.depth_mm[1] = k < 5 ? 0 : 1000;    // in fewer than half
    f.depth_mm[2] = k < 7 ? 1200 : 900;  // a hand came in
  }
  std::vector<const DepthFrame*> ptr;
  for (const DepthFrame& f : frames) ptr.push_back(&f);
  const DepthFrame still = StillDepth(ptr);
  EXPECT_EQ(still.index, 7u);
  EXPECT_EQ(still.at(0, 0), 1000);
  EXPECT_EQ(still.at(1, 0), 0);
  EXPECT_EQ(still.at(2, 0), 900);
  auto plate_error = [](const DepthFrame& f) {
    double sum = 0;
    for (int y = 1; y < 48; ++y)
      for (int x = 0; x < 64; ++x) {
        const double e = f.at(x, y) - (x < 32 ? 1196.0 : 1200.0);
        sum += e * e;
      }
    return std::sqrt(sum / (47 * 64));
  };
  const double one = plate_error(frames[0]), pooled = plate_error(still);
  std::cout << "[ figures  ] rms error: one frame " << one << " mm, eight pooled " << pooled << " mm\n";
  EXPECT_GT(one, 2.5);
  EXPECT_LT(pooled, 1.2);
  EXPECT_THROW(StillDepth({}), CheckError);
  DepthFrame other = frames[0];
  other.width = 32;
  ptr.push_back(&other);
  EXPECT_THROW(StillDepth(ptr), CheckError);
}

TEST(Sensing, RandomFramesReplayBitExact) {
  const std::string folder = test::OutputDir() + "/random_recording";
  std::filesystem::remove_all(folder);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> u16(0, 65535), u8(0, 255);
  DepthFrame d;
  d.intrinsics = Kinect();
  d.width = 64, d.height = 48;
  d.timestamp_s = 1.0 / 3.0;  // not representable in a few digits
  for (int i = 0; i < 64 * 48; ++i) d.depth_mm.push_back(static_cast<uint16_t>(u16(rng)));
  ColorFrame c;
  c.image = Image(32, 16);
  for (auto& b : c.image.rgba) b = static_cast<uint8_t>(u8(rng));
  {
    Recorder r(folder);
    r.Write(d);
    r.Write(c);
  }
  auto replay = OpenReplay(folder);
  EXPECT_TRUE(replay->HasDepth());
  const auto rd = replay->NextDepth();
  ASSERT_TRUE(rd);
  EXPECT_EQ(rd->depth_mm, d.depth_mm);
  EXPECT_EQ(rd->timestamp_s, d.timestamp_s);
  EXPECT_EQ(replay->NextColor()->image.rgba, c.image.rgba);
}

TEST(Sensing, ReplayOfAMissingOrDamagedRecordingIsAClearError) {
  EXPECT_THROW(OpenReplay(test::OutputDir() + "/no_recording_here"), InputError);
  const std::string folder = test::OutputDir() + "/damaged_recording";
  std::filesystem::remove_all(folder);
  {
    Recorder r(folder);
    DepthFrame d;
    d.intrinsics = Kinect();
    d.width = 64, d.height = 48;
    d.depth_mm.assign(64 * 48, 1000);
    r.Write(d);
  }
  std::ofstream(folder + "/depth/000000.png") << "truncated";
  auto replay = OpenReplay(folder);
  try {
    replay->NextDepth();
    FAIL() << "a damaged frame replayed";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("000000.png"), std::string::npos) << e.what();
  }
}

TEST(Sensing, LiveDriversWithoutHardwareSayWhatIsMissing) {
  // This machine has no depth sensor and no camera: both drivers must say so, not crash.
  try {
    OpenOpenNi2("");
    GTEST_SKIP() << "an OpenNI2 device is connected";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("OpenNI2"), std::string::npos) << e.what();
    std::cout << "[ message  ] " << e.what() << "\n";
  }
  try {
    OpenVideoCapture(57, {});
    FAIL() << "camera 57 opened";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no camera at index 57"), std::string::npos) << e.what();
    std::cout << "[ message  ] " << e.what() << "\n";
  }
}

TEST(Sensing, ColorOffsetBesideARecordingRoundTrips) {
  const std::string folder = test::OutputDir() + "/color_offset";
  std::filesystem::remove_all(folder);
  std::filesystem::create_directories(folder);
  EXPECT_FALSE(LoadColorOffset(folder)) << "none written yet";
  const Pose depth_from_camera = Pose::FromEulerXyz(0.01, -0.02, 0.03, {0.025, -0.001, 0.002});
  SaveColorOffset(folder, depth_from_camera);
  const auto back = LoadColorOffset(folder);
  ASSERT_TRUE(back);
  EXPECT_LT((back->Matrix() - depth_from_camera.Matrix()).norm(), 1e-8);
  std::ofstream(folder + "/color_offset.yaml") << "translation: [0, 0]\nrotation_xyzw: [0, 0, 0, 1]\n";
  EXPECT_THROW(LoadColorOffset(folder), InputError);
}

}  // namespace
}  // namespace sar
