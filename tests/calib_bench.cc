// Calibration benchmark (issue #4), side by side with OpenCV contrib's decoder on the same images:
// cv::structured_light::GrayCodePattern generates the same pattern sequence (MSB-first gray code,
// pattern then inverse, columns then rows; white and black kept apart), so both decode one
// capture of the simulated rig. Prints agreement, correctness against the ground truth and the
// time ratio; then times a full calibration of 5 poses. Run: build/release/tests/calib_bench
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <opencv2/structured_light.hpp>

#include "sar/calib/calibrate.h"
#include "sar/sim/simulator.h"

namespace sar {
namespace {

struct Capture {
  calib::GrayCodePatterns patterns;
  std::vector<Image> images;
  std::vector<cv::Mat> cv_patterns;  // OpenCV's input: the 42 pattern captures, grey
  cv::Mat white, black;
  sim::CameraShot truth;
};

Capture& Shared() {
  static Capture shared = [] {
    Capture c;
    auto platform = gfx::CreatePlatform();
    rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig("sim"));
    rig.camera.exposure = 1.0;
    sim::Simulator sim(rig, *platform);
    sim.SetChessboardPose(rig::CalibrationBoardPoses(rig.scene.chessboard)[0]);
    c.patterns = calib::GrayCodePatterns::For(rig.projector.intrinsics.width, rig.projector.intrinsics.height);
    c.images = sim.RenderCameraSequence(c.patterns.All(), 0.0, 0);
    c.truth = sim.RenderCamera(c.patterns.Pattern(0), 0.0, 0);
    for (size_t i = 0; i < c.images.size(); ++i) {
      cv::Mat grey(c.images[i].height, c.images[i].width, CV_8UC1);
      for (size_t p = 0; p < grey.total(); ++p) grey.data[p] = c.images[i].rgba[p * 4];
      if (i == 0)
        c.white = grey;
      else if (i == 1)
        c.black = grey;
      else
        c.cv_patterns.push_back(grey);
    }
    return c;
  }();
  return shared;
}

// OpenCV's projector-camera decoding: its shadow mask, then getProjPixel for every pixel.
void DecodeOpenCv(const Capture& c, std::vector<int>* col, std::vector<int>* row) {
  cv::structured_light::GrayCodePattern::Params params;
  params.width = c.patterns.width;
  params.height = c.patterns.height;
  auto g = cv::structured_light::GrayCodePattern::create(params);
  g->setWhiteThreshold(4);
  g->setBlackThreshold(20);  // as our min_contrast
  const int w = c.white.cols, h = c.white.rows;
  col->assign(static_cast<size_t>(w) * h, -1);
  row->assign(static_cast<size_t>(w) * h, -1);
  cv::Point proj;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (c.white.at<uchar>(y, x) - c.black.at<uchar>(y, x) <= 20) continue;
      if (g->getProjPixel(c.cv_patterns, x, y, proj)) continue;  // true: an error
      if (proj.x < 0 || proj.y < 0 || proj.x >= c.patterns.width || proj.y >= c.patterns.height) continue;
      (*col)[static_cast<size_t>(y) * w + x] = proj.x;
      (*row)[static_cast<size_t>(y) * w + x] = proj.y;
    }
  }
}

void Ours(benchmark::State& state) {
  const Capture& c = Shared();
  for (auto _ : state) benchmark::DoNotOptimize(calib::DecodeGrayCode(c.patterns, c.images));
}

void OpenCvStructuredLight(benchmark::State& state) {
  const Capture& c = Shared();
  std::vector<int> col, row;
  for (auto _ : state) {
    DecodeOpenCv(c, &col, &row);
    benchmark::DoNotOptimize(col.data());
  }
}

BENCHMARK(Ours)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(OpenCvStructuredLight)->Unit(benchmark::kMillisecond)->UseRealTime();

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void CompareAndTimeCalibration() {
  const Capture& c = Shared();
  auto t0 = std::chrono::steady_clock::now();
  const calib::DecodedMaps ours = calib::DecodeGrayCode(c.patterns, c.images);
  const double ours_s = Seconds(t0);
  std::vector<int> col, row;
  t0 = std::chrono::steady_clock::now();
  DecodeOpenCv(c, &col, &row);
  const double cv_s = Seconds(t0);
  size_t both = 0, same = 0, lit = 0, ours_right = 0, cv_right = 0;
  for (size_t i = 0; i < col.size(); ++i) {
    const bool a = ours.column[i] >= 0, b = col[i] >= 0;
    if (a && b) {
      ++both;
      same += ours.column[i] == col[i] && ours.row[i] == row[i];
    }
    const float u = c.truth.projector_uv[2 * i], v = c.truth.projector_uv[2 * i + 1];
    if (std::isnan(u)) continue;
    ++lit;
    ours_right += a && std::abs(ours.column[i] - u) <= 1 && std::abs(ours.row[i] - v) <= 1;
    cv_right += b && std::abs(col[i] - u) <= 1 && std::abs(row[i] - v) <= 1;
  }
  std::cout << "decoding " << c.images.size() << " images of " << c.white.cols << "x" << c.white.rows << ":\n"
            << "  agreement: " << 100.0 * same / both << " % of the " << both
            << " pixels both decode have the same projector pixel\n"
            << "  right within 1 px of the truth, of " << lit << " lit pixels: ours " << 100.0 * ours_right / lit
            << " %, OpenCV " << 100.0 * cv_right / lit << " %\n"
            << "  one run: ours " << ours_s * 1000 << " ms, OpenCV " << cv_s * 1000
            << " ms (OpenCV / ours = " << cv_s / ours_s << ")\n";

  // Full calibration of 5 poses (decoding included, capture not).
  auto platform = gfx::CreatePlatform();
  rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig("sim"));
  rig.camera.exposure = 1.0;
  sim::Simulator sim(rig, *platform);
  const std::vector<Pose> poses = rig::CalibrationBoardPoses(rig.scene.chessboard);
  std::vector<std::vector<Image>> captures;
  for (int i = 0; i < 5; ++i) {
    sim.SetChessboardPose(poses[i]);
    captures.push_back(sim.RenderCameraSequence(c.patterns.All(), 0.0, 1000 * i));
  }
  t0 = std::chrono::steady_clock::now();
  std::vector<calib::BoardView> views;
  for (int i = 0; i < 5; ++i) {
    views.push_back({"pose_" + std::to_string(i), captures[i][0], calib::DecodeGrayCode(c.patterns, captures[i])});
  }
  calib::ProjectorCalibrationOptions o;
  o.board = {rig.scene.chessboard.inner_cols, rig.scene.chessboard.inner_rows, rig.scene.chessboard.square_m};
  const calib::ProjectorCalibration cal =
      calib::CalibrateProjectorCamera(views, c.patterns.width, c.patterns.height, o);
  std::cout << "full calibration of 5 poses (decoding included): " << Seconds(t0) << " s; projector RMS "
            << cal.projector_rms_px << " px, stereo RMS " << cal.stereo_rms_px << " px\n";
}

}  // namespace
}  // namespace sar

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  sar::CompareAndTimeCalibration();
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
