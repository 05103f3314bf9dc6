#include "sar/media/video.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <thread>

#include "sar/core/error.h"
#include "test_support.h"

namespace sar::media {
namespace {

constexpr int kBits = 8, kBlock = 16;

// Writes a clip whose frame i shows i in binary as a row of black/white blocks (survives lossy
// compression) over a moving gradient (so the codec has real motion to predict).
std::string WriteIndexedClip(const std::string& name, const std::string& fourcc, int frames, double fps) {
  const std::string path = test::OutputDir() + "/" + name;
  cv::VideoWriter w(path,
                    cv::CAP_FFMPEG,
                    cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]),
                    fps,
                    cv::Size(kBits * kBlock, 96));
  EXPECT_TRUE(w.isOpened()) << path;
  for (int i = 0; i < frames; ++i) {
    cv::Mat m(96, kBits * kBlock, CV_8UC3);
    for (int y = 0; y < m.rows; ++y) {
      for (int x = 0; x < m.cols; ++x) m.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar((x + 3 * i) % 256), uchar(y * 2), 90);
    }
    for (int b = 0; b < kBits; ++b) {
      const cv::Scalar c = ((i >> b) & 1) ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0);
      cv::rectangle(m, cv::Rect(b * kBlock, 0, kBlock, 2 * kBlock), c, cv::FILLED);
    }
    w.write(m);
  }
  return path;
}

int ReadIndex(const Image& img) {
  int v = 0;
  for (int b = 0; b < kBits; ++b) {
    if (img.at(b * kBlock + kBlock / 2, kBlock)[0] > 128) v |= 1 << b;
  }
  return v;
}

class IndexedClip : public ::testing::TestWithParam<const char*> {};

TEST_P(IndexedClip, FrameForATimeIsTheFrameOfThatTime) {
  const std::string fourcc = GetParam();
  const std::string ext = fourcc == "MJPG" ? ".avi" : ".mp4";
  const std::string path = WriteIndexedClip("indexed_" + fourcc + ext, fourcc, 120, 25.0);
  VideoPlayer player(path);
  ASSERT_EQ(player.info().frame_count, 120);
  EXPECT_DOUBLE_EQ(player.info().fps, 25.0);
  EXPECT_NEAR(player.info().duration_s, 4.8, 1e-9);

  // Random seeks, forwards and backwards, including exact frame boundaries.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> t(0.0, 4.9);
  for (int k = 0; k < 40; ++k) {
    const double ts = k % 4 == 0 ? (k * 37 % 120) / 25.0 : t(rng);
    const Image img = player.FrameAt(ts);
    EXPECT_EQ(ReadIndex(img), FrameIndexAt(ts, 25.0, 120)) << fourcc << " t = " << ts;
  }
  // Playing through: consecutive frames decode forward without seeking each time.
  const int64_t seeks_before = player.seeks();
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(ReadIndex(player.FrameAt(1.0 + i / 25.0)), 25 + i);
  }
  EXPECT_LE(player.seeks() - seeks_before, 1);
}

INSTANTIATE_TEST_SUITE_P(Codecs, IndexedClip, ::testing::Values("MJPG", "mp4v"));

// A real video file not made here (OpenCV's sample, from opencv-doc): the frame for a time, after
// random seeks, equals the frame reached by decoding from the start.
TEST(VideoPlayer, SeeksInARealFileMatchSequentialDecoding) {
  const std::string path = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  ASSERT_TRUE(std::filesystem::exists(path)) << "install opencv-doc (./setup.sh)";
  cv::VideoCapture cap(path, cv::CAP_FFMPEG);
  std::vector<cv::Mat> reference;
  cv::Mat m;
  while (reference.size() < 200 && cap.read(m)) reference.push_back(m.clone());
  ASSERT_EQ(reference.size(), 200u);

  VideoPlayer player(path);
  const double fps = player.info().fps;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> pick(0, 199);
  for (int k = 0; k < 25; ++k) {
    const int i = pick(rng);
    const Image img = player.FrameAt((i + 0.5) / fps);
    cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<uint8_t*>(img.rgba.data())), bgr;
    cv::cvtColor(rgba, bgr, cv::COLOR_RGBA2BGR);
    const double diff = cv::norm(bgr, reference[i], cv::NORM_L1) / bgr.total() / 3;
    // The next frame differs from this one by much more than decoding noise.
    const double to_next = cv::norm(reference[i], reference[std::min(i + 1, 199)], cv::NORM_L1) / bgr.total() / 3;
    EXPECT_LT(diff, 0.5) << "frame " << i << " (next frame differs by " << to_next << ")";
  }
}

TEST(VideoPlayer, TryFrameAtNeverBlocksAndCatchesUp) {
  const std::string path = WriteIndexedClip("indexed_try.avi", "MJPG", 60, 30.0);
  VideoPlayer player(path);
  Image frame;
  bool got = false;
  for (int spin = 0; spin < 2000 && !got; ++spin) {
    got = player.TryFrameAt(1.0, &frame);
    if (!got) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_TRUE(got);
  EXPECT_EQ(ReadIndex(frame), 30);
}

TEST(VideoPlayer, BadFilesAreInputErrorsNamingTheFile) {
  const std::string garbage = test::OutputDir() + "/not_a_video.mp4";
  { std::ofstream(garbage) << "this is not a video"; }
  for (const std::string& p : {garbage, test::OutputDir() + "/missing.mp4"}) {
    try {
      ProbeVideo(p);
      FAIL() << p;
    } catch (const InputError& e) {
      EXPECT_EQ(e.where().file, p);
    }
  }
}

TEST(Playback, PlayPauseSeekLoop) {
  Playback p(10.0, 2.0, 6.0, /*loop=*/true);
  EXPECT_DOUBLE_EQ(p.MediaTime(0), 2.0);
  EXPECT_FALSE(p.playing(0));
  p.Play(100.0);
  EXPECT_DOUBLE_EQ(p.MediaTime(101.5), 3.5);
  EXPECT_NEAR(p.MediaTime(105.0), 3.0, 1e-12);  // looped: 2 + (5 mod 4)
  p.Pause(105.0);
  EXPECT_NEAR(p.MediaTime(200.0), 3.0, 1e-12);
  p.SeekFraction(0.5, 200.0);
  EXPECT_DOUBLE_EQ(p.MediaTime(300.0), 4.0);
  EXPECT_DOUBLE_EQ(p.Fraction(300.0), 0.5);

  Playback once(10.0, 0.0, -1, /*loop=*/false);
  once.Play(0);
  EXPECT_DOUBLE_EQ(once.MediaTime(12.0), 10.0);
  EXPECT_FALSE(once.playing(12.0));
  once.TogglePlay(12.0);  // play at the end starts again
  EXPECT_DOUBLE_EQ(once.MediaTime(13.0), 1.0);
}

TEST(FrameIndexAt, BoundariesAndClamping) {
  EXPECT_EQ(FrameIndexAt(0.0, 30, 90), 0);
  EXPECT_EQ(FrameIndexAt(1.0, 30, 90), 30);     // 1.0 * 30 exactly
  EXPECT_EQ(FrameIndexAt(0.1 * 3, 10, 90), 3);  // 0.30000000000000004 * 10
  EXPECT_EQ(FrameIndexAt(29.0 / 30.0, 30, 90), 29);
  EXPECT_EQ(FrameIndexAt(-1.0, 30, 90), 0);
  EXPECT_EQ(FrameIndexAt(100.0, 30, 90), 89);
  EXPECT_EQ(FrameIndexAt(std::nan(""), 30, 90), 0);
}

}  // namespace
}  // namespace sar::media
