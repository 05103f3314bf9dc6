// The simulated rig against its own ground truth (issue #3).
#include "sar/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "sar/assets/primitives.h"
#include "sar/camera/gl_projection.h"
#include "sar/core/stats.h"
#include "sar/sim/scan_path.h"
#include "test_support.h"

namespace sar::sim {
namespace {

// The default rig's devices, as drawn (these tests check the renderer against the devices it
// renders with), over an empty bench (3 x 3 m, so it fills every view).
rig::Rig EmptyBenchRig() {
  rig::Rig rig = rig::AsDrawn(rig::WithOnlyTheBoard(rig::LoadRig("sim")));
  rig.scene.has_chessboard = false;
  rig.scene.bench_size_m = {3.0, 3.0};
  return rig;
}

class SimulatorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { platform_ = gfx::CreatePlatform().release(); }
  static void TearDownTestSuite() { delete platform_; }
  static gfx::Platform* platform_;
};
gfx::Platform* SimulatorTest::platform_ = nullptr;

TEST_F(SimulatorTest, DepthOfAPlaneMatchesTheNoiseModelAtTwoDistances) {
  for (double z : {0.8, 1.6}) {
    rig::Rig rig = EmptyBenchRig();
    // The noise model alone: the default twin's structured-light effects (the warp adds its own
    // spread over a plane) are measured by the tests below.
    ASSERT_TRUE(rig.depth.ApplyProfile("basic"));
    rig.depth.workbench_from_device = LookAt({0, 0, z}, {0, 0, 0}, {0, 1, 0});  // straight down
    Simulator sim(rig, *platform_);
    double sum = 0, sum2 = 0;
    size_t n = 0;
    for (uint64_t frame = 0; frame < 3; ++frame) {
      const DepthFrame f = sim.RenderDepth(0.0, frame);
      for (uint16_t d : f.depth_mm) {
        if (d == 0) continue;
        sum += d * 0.001, sum2 += d * 0.001 * d * 0.001, ++n;
      }
    }
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    const double sigma = rig.depth.AxialSigma(z);
    std::cout << "[ figures  ] plane at " << z << " m: mean " << mean * 1000 << " mm, sd " << sd * 1000
              << " mm (model sigma " << sigma * 1000 << " mm), " << n / 3 << " valid pixels per frame\n";
    EXPECT_GT(n / 3, 0.95 * 640 * 480);
    EXPECT_NEAR(mean, z, 0.001);
    EXPECT_NEAR(sd, sigma, 0.2 * sigma);
  }
}

TEST_F(SimulatorTest, ProjectedSpotsLandWhereGeometrySaysWithin0p5Px) {
  rig::Rig rig = EmptyBenchRig();
  rig.scene.ambient = 0.0;
  rig.camera.shot_noise = rig.camera.read_noise = 0.0;
  Simulator sim(rig, *platform_);
  const PinholeCamera& pk = rig.projector.intrinsics;
  const PinholeCamera& ck = rig.camera.intrinsics;
  Image projector(pk.width, pk.height);
  for (size_t i = 3; i < projector.rgba.size(); i += 4) projector.rgba[i] = 255;
  std::vector<Eigen::Vector2i> spots;
  for (int v = 120; v < pk.height - 60; v += 130)
    for (int u = 100; u < pk.width - 60; u += 160) spots.emplace_back(u, v);
  for (const auto& s : spots)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        uint8_t* p = projector.at(s.x() + dx, s.y() + dy);
        p[0] = p[1] = p[2] = 255;
      }
  const CameraShot shot = sim.RenderCamera(projector, 0.0, 0);
  const Pose camera_from_workbench = rig.camera.workbench_from_device.Inverse();
  double worst = 0, sum2 = 0;
  int measured = 0;
  for (const auto& s : spots) {
    // Analytic: the projector ray through the spot's centre, on the bench, into the camera.
    const Eigen::Vector3d ray = rig.projector.workbench_from_device.RotationMatrix() * *pk.Unproject(s.cast<double>());
    const Eigen::Vector3d o = rig.projector.workbench_from_device.translation();
    const Eigen::Vector3d on_bench = o + ray * (-o.z() / ray.z());
    const Eigen::Vector2d expected = ck.Project(camera_from_workbench * on_bench);
    if (!ck.InImage(expected)) continue;
    double sw = 0, su = 0, sv = 0;
    for (int y = static_cast<int>(expected.y()) - 12; y <= static_cast<int>(expected.y()) + 12; ++y)
      for (int x = static_cast<int>(expected.x()) - 12; x <= static_cast<int>(expected.x()) + 12; ++x) {
        if (x < 0 || y < 0 || x >= ck.width || y >= ck.height) continue;
        // Back to linear light before weighting (the camera encodes with gamma).
        const double w = std::pow(shot.frame.image.at(x, y)[0] / 255.0, rig.camera.gamma);
        sw += w, su += w * x, sv += w * y;
      }
    ASSERT_GT(sw, 0.5) << "no spot near " << expected.transpose();
    const double err = (Eigen::Vector2d(su / sw, sv / sw) - expected).norm();
    worst = std::max(worst, err);
    sum2 += err * err;
    ++measured;
  }
  std::cout << "[ figures  ] " << measured << " projector spots: camera position vs geometry RMS "
            << std::sqrt(sum2 / measured) << " px, max " << worst << " px\n";
  EXPECT_GE(measured, 20);
  EXPECT_LT(worst, 0.5);
}

// The projector's optics: its blur circle grows away from its focus as a thin lens says, a black
// pixel still gives its black level, and the camera loses light towards its corners.
TEST_F(SimulatorTest, TheProjectorBlursAwayFromFocusItsBlackIsNotBlackAndTheCameraVignettes) {
  rig::Rig rig = EmptyBenchRig();
  rig.scene.ambient = 0.0;
  rig.camera.shot_noise = rig.camera.read_noise = rig.camera.blur_px = rig.camera.vignetting = 0.0;
  rig.camera.exposure = 1.0;
  rig.projector.black_level = 0.0;
  const PinholeCamera& pk = rig.projector.intrinsics;
  const auto linear = [&](const Image& im, size_t i) { return std::pow(im.rgba[i * 4] / 255.0, rig.camera.gamma); };
  Image white(pk.width, pk.height), edge(pk.width, pk.height), black(pk.width, pk.height);
  std::fill(white.rgba.begin(), white.rgba.end(), 255);
  for (size_t i = 3; i < black.rgba.size(); i += 4) black.rgba[i] = 255;
  for (int y = 0; y < pk.height; ++y)
    for (int x = 0; x < pk.width; ++x) {
      uint8_t* p = edge.at(x, y);
      p[0] = p[1] = p[2] = x < pk.width / 2 ? 255 : 0, p[3] = 255;
    }
  // The projector straight down at `height` over a flat bench: every point at one distance. The
  // light across the edge (between pixels 639 and 640) is a ramp 2 r wide.
  const auto ramp_half_width = [&](double height) {
    rig.projector.workbench_from_device = LookAt({0, 0, height}, {0, 0, 0}, {0, 1, 0});
    Simulator sim(rig, *platform_);
    const CameraShot w = sim.RenderCamera(white, 0.0, 0), e = sim.RenderCamera(edge, 0.0, 0);
    double su = 0, sr = 0, suu = 0, sur = 0;
    int n = 0;
    for (size_t i = 0; i < w.surface.size(); ++i) {
      const double u = w.projector_uv[2 * i];
      if (std::isnan(u) || linear(w.frame.image, i) < 0.05) continue;
      const double ratio = linear(e.frame.image, i) / linear(w.frame.image, i);
      if (ratio < 0.15 || ratio > 0.85) continue;  // on the ramp
      su += u, sr += ratio, suu += u * u, sur += u * ratio, ++n;
    }
    const double slope = (n * sur - su * sr) / (n * suu - su * su);  // -1 / (2 r)
    return -1 / (2 * slope);
  };
  rig.projector.focus_m = 1.18;
  rig.projector.aperture_m = 0.008;
  for (const double height : {1.18, 0.90}) {
    const double d = pk.fx * rig.projector.aperture_m * std::abs(1 / 1.18 - 1 / height);
    const double expected = std::sqrt(0.25 + 3.0 / 16 * d * d);
    const double r = ramp_half_width(height);
    std::cout << "[ figures  ] projector focused at 1.18 m, the bench at " << height
              << " m: the edge's ramp half-width " << r << " px (thin lens, blur circle " << d << " px: " << expected
              << " px)\n";
    EXPECT_NEAR(r, expected, 0.1 * expected);
  }
  // Black level: a black image against a white one, pixel by pixel, in linear light.
  rig.projector.black_level = 0.01;
  rig.projector.focus_m = 0;
  rig.projector.workbench_from_device = LookAt({0, 0, 1.0}, {0, 0, 0}, {0, 1, 0});
  {
    Simulator sim(rig, *platform_);
    const CameraShot w = sim.RenderCamera(white, 0.0, 0), b = sim.RenderCamera(black, 0.0, 0);
    std::vector<double> ratios;
    for (size_t i = 0; i < w.surface.size(); ++i)
      if (!std::isnan(w.projector_uv[2 * i]) && linear(w.frame.image, i) > 0.2)
        ratios.push_back(linear(b.frame.image, i) / linear(w.frame.image, i));
    const double median = Percentile(ratios, 0.5);
    std::cout << "[ figures  ] black level 0.01: a black image gives " << median << " of white\n";
    EXPECT_NEAR(median, 0.01, 0.002);
  }
  // Vignetting: ambient light only, a uniform bench; the corners against the middle.
  rig.scene.ambient = 0.3;
  rig.camera.vignetting = 0.3;
  {
    Simulator sim(rig, *platform_);
    const Image im = sim.RenderCamera({}, 0.0, 0).frame.image;
    const int w = im.width, h = im.height;
    const auto at = [&](int x, int y) { return linear(im, static_cast<size_t>(y) * w + x); };
    const double corner = (at(0, 0) + at(w - 1, 0) + at(0, h - 1) + at(w - 1, h - 1)) / 4;
    const double middle = (at(w / 2, h / 2) + at(w / 2 - 1, h / 2 - 1)) / 2;
    std::cout << "[ figures  ] vignetting 0.3: corners " << corner / middle << " of the middle\n";
    EXPECT_NEAR(corner / middle, 0.7, 0.02);
  }
}

TEST_F(SimulatorTest, GroundTruthMapIsTheAnalyticProjection) {
  rig::Rig rig = EmptyBenchRig();
  Simulator sim(rig, *platform_);
  Image white(rig.projector.intrinsics.width, rig.projector.intrinsics.height);
  std::fill(white.rgba.begin(), white.rgba.end(), 255);
  const CameraShot shot = sim.RenderCamera(white, 0.0, 0);
  const PinholeCamera& ck = rig.camera.intrinsics;
  const Pose projector_from_workbench = rig.projector.workbench_from_device.Inverse();
  double worst = 0;
  int checked = 0;
  for (int y = 10; y < ck.height; y += 37) {
    for (int x = 10; x < ck.width; x += 41) {
      const size_t i = static_cast<size_t>(y) * ck.width + x;
      if (std::isnan(shot.projector_uv[2 * i])) continue;
      // The camera ray of pixel (x, y) on the bench, into the projector.
      const Eigen::Vector3d ray = rig.camera.workbench_from_device.RotationMatrix() * *ck.Unproject({x, y});
      const Eigen::Vector3d o = rig.camera.workbench_from_device.translation();
      const Eigen::Vector2d uv =
          rig.projector.intrinsics.Project(projector_from_workbench * (o + ray * (-o.z() / ray.z())));
      worst = std::max(worst, (uv - Eigen::Vector2d(shot.projector_uv[2 * i], shot.projector_uv[2 * i + 1])).norm());
      ++checked;
    }
  }
  std::cout << "[ figures  ] ground-truth map vs analytic, " << checked << " pixels: max " << worst << " px\n";
  EXPECT_GT(checked, 300);
  EXPECT_LT(worst, 0.05);
}

// True when the segment a->b passes through the axis-aligned box [lo, hi].
bool SegmentHitsBox(const Eigen::Vector3d& a,
                    const Eigen::Vector3d& b,
                    const Eigen::Vector3d& lo,
                    const Eigen::Vector3d& hi) {
  double t0 = 0, t1 = 1;
  const Eigen::Vector3d d = b - a;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - a[k]) / d[k], tb = (hi[k] - a[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

TEST_F(SimulatorTest, APartCastsItsShadowWhereGeometrySays) {
  // A 100 x 100 x 200 mm block on the bench at (0, 0.2); the projector shows white. The camera
  // looks from the side here, so that it sees the shadow (beside the projector, it would not).
  const std::string cube = test::OutputDir() + "/shadow_cube.glb";
  SaveGlb(cube,
          MakeMesh({Transformed(MakeBox({0.1f, 0.1f, 0.2f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.1f)))}));
  rig::Rig rig = EmptyBenchRig();
  rig.camera.workbench_from_device = LookAt({0.7, 0.45, 0.9}, {0, 0.3, 0}, {0, 0, 1});
  rig.scene.parts.push_back({"cube", cube, 1.0, {0.6, 0.6, 0.6}, Pose::FromEulerXyz(0, 0, 0, {0, 0.2, 0})});
  Simulator sim(rig, *platform_);
  Image white(rig.projector.intrinsics.width, rig.projector.intrinsics.height);
  std::fill(white.rgba.begin(), white.rgba.end(), 255);
  const CameraShot shot = sim.RenderCamera(white, 0.0, 0);
  const Eigen::Vector3d lo(-0.05, 0.15, 0), hi(0.05, 0.25, 0.2);
  const Eigen::Vector3d proj = rig.projector.workbench_from_device.translation();
  const Eigen::Vector3d cam = rig.camera.workbench_from_device.translation();
  const Pose camera_from_workbench = rig.camera.workbench_from_device.Inverse();
  int agree = 0, total = 0, shadowed = 0;
  for (double y = 0.0; y < 0.6; y += 0.004) {
    for (double x = -0.2; x < 0.2; x += 0.004) {
      const Eigen::Vector3d b(x, y, 0);
      if (b.x() > lo.x() - 0.003 && b.x() < hi.x() + 0.003 && b.y() > lo.y() - 0.003 && b.y() < hi.y() + 0.003)
        continue;
      // Certain points only: the same verdict 3 mm around.
      bool certain = true;
      const bool in_shadow = SegmentHitsBox(b, proj, lo, hi);
      for (auto [dx, dy] : {std::pair{0.003, 0.0}, {-0.003, 0.0}, {0.0, 0.003}, {0.0, -0.003}}) {
        certain &= SegmentHitsBox(b + Eigen::Vector3d(dx, dy, 0), proj, lo, hi) == in_shadow;
      }
      if (!certain || SegmentHitsBox(b, cam, lo, hi)) continue;  // unsure, or the camera cannot see it
      const Eigen::Vector2d px = rig.camera.intrinsics.Project(camera_from_workbench * b);
      if (!rig.camera.intrinsics.InImage(px)) continue;
      const size_t i = static_cast<size_t>(std::lround(px.y())) * rig.camera.intrinsics.width + std::lround(px.x());
      const bool sim_lit = !std::isnan(shot.projector_uv[2 * i]);
      if (!sim_lit && !rig.projector.intrinsics.InImage(
                          rig.projector.intrinsics.Project(rig.projector.workbench_from_device.Inverse() * b)))
        continue;
      ++total;
      shadowed += in_shadow;
      agree += sim_lit != in_shadow;
    }
  }
  std::cout << "[ figures  ] shadow: " << agree << " of " << total << " bench points agree with geometry (" << shadowed
            << " in shadow)\n";
  EXPECT_GT(shadowed, 100);
  EXPECT_GE(agree, total * 0.99);
}

// ---- The structured-light profile (docs/rig.md, "Depth sensor profiles"): each effect against
// the basic profile on the same scene, measured from the frames alone.

// The bench straight below the depth sensor at `z`, with `profile`'s noise; optionally a
// 10 x 10 x 10 cm block at the centre.
rig::Rig BenchBelow(double z, const std::string& profile, bool block = false) {
  rig::Rig rig = EmptyBenchRig();
  rig.depth.workbench_from_device = LookAt({0, 0, z}, {0, 0, 0}, {0, 1, 0});
  EXPECT_TRUE(rig.depth.ApplyProfile(profile));
  if (block) {
    const std::string cube = test::OutputDir() + "/depth_block.glb";
    SaveGlb(cube,
            MakeMesh({Transformed(MakeBox({0.1f, 0.1f, 0.1f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.05f)))}));
    rig.scene.parts.push_back({"block", cube, 1.0, {0.6, 0.6, 0.6}, Pose()});
  }
  return rig;
}

TEST_F(SimulatorTest, StructuredLightNoiseIsCorrelatedOverTheMatchersWindow) {
  // The difference of two frames of a plane: the fixed warp cancels, the noise stays.
  for (const std::string profile : {"basic", "structured_light"}) {
    Simulator sim(BenchBelow(1.0, profile), *platform_);
    const DepthFrame a = sim.RenderDepth(0.0, 1), b = sim.RenderDepth(0.0, 2);
    const int w = a.width, h = a.height;
    auto diff = [&](int x, int y) {
      const size_t i = static_cast<size_t>(y) * w + x;
      return a.depth_mm[i] && b.depth_mm[i] ? static_cast<double>(a.depth_mm[i]) - b.depth_mm[i] : NAN;
    };
    double s00 = 0, s03 = 0;
    int n = 0;
    for (int y = 40; y < h - 40; ++y) {
      for (int x = 40; x < w - 40; ++x) {
        const double d0 = diff(x, y), d3 = diff(x + 3, y);
        if (std::isnan(d0) || std::isnan(d3)) continue;
        s00 += d0 * d0, s03 += d0 * d3, ++n;
      }
    }
    const double corr = s03 / s00;
    std::cout << "[ figures  ] " << profile << ": noise correlation at 3 px " << corr << " over " << n << " pixels\n";
    if (profile == "basic") {
      EXPECT_LT(corr, 0.1);
    } else {
      EXPECT_GT(corr, 0.25);  // a 9 x 9 box over 60 % of the variance: 0.4 before quantisation
    }
  }
}

TEST_F(SimulatorTest, StructuredLightHasAFixedWarpGrowingWithDistanceSquared) {
  // The mean of 12 frames in 20 x 20 pixel blocks: the noise averages out, the warp stays.
  auto warp_rms_mm = [&](double z, const std::string& profile) {
    Simulator sim(BenchBelow(z, profile), *platform_);
    const int w = 640, h = 480, cell = 20;
    std::vector<double> sum((w / cell) * (h / cell), 0.0);
    std::vector<int> count(sum.size(), 0);
    for (uint64_t frame = 0; frame < 12; ++frame) {
      const DepthFrame f = sim.RenderDepth(0.0, frame);
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          const uint16_t d = f.depth_mm[static_cast<size_t>(y) * w + x];
          if (d == 0) continue;
          const size_t c = static_cast<size_t>(y / cell) * (w / cell) + x / cell;
          sum[c] += d - 1000 * z, ++count[c];
        }
      }
    }
    double s2 = 0;
    int n = 0;
    for (size_t c = 0; c < sum.size(); ++c) {
      if (count[c] < 100) continue;
      const double m = sum[c] / count[c];
      s2 += m * m, ++n;
    }
    return std::sqrt(s2 / n);
  };
  const double basic = warp_rms_mm(1.0, "basic"), at_08 = warp_rms_mm(0.8, "structured_light"),
               at_14 = warp_rms_mm(1.4, "structured_light");
  std::cout << "[ figures  ] fixed depth error (RMS of 20 px block means of 12 frames): basic " << basic
            << " mm at 1.0 m; structured light " << at_08 << " mm at 0.8 m, " << at_14 << " mm at 1.4 m\n";
  EXPECT_LT(basic, 0.5);
  // 3 mm at 1 m, as z^2: 1.9 mm at 0.8 m and 5.9 mm at 1.4 m (the image covers less of the
  // bench farther away, but the field is fixed in the image).
  EXPECT_NEAR(at_08, 3.0 * 0.64, 0.6);
  EXPECT_NEAR(at_14, 3.0 * 1.96, 1.5);
}

TEST_F(SimulatorTest, TheEmitterShadowsTheBenchBesideABlockByTheDisparityStep) {
  // Missing readings in the rows through the block: with the emitter's shadow, a band beside it
  // as wide as the disparity difference between its top and the bench, fb (1/0.9 - 1/1.0).
  auto missing_per_row = [&](bool shadow) {
    rig::Rig rig = BenchBelow(1.0, "basic", true);
    rig.depth.ir_shadow = shadow;
    Simulator sim(rig, *platform_);
    const DepthFrame f = sim.RenderDepth(0.0, 0);
    double missing = 0;
    int rows = 0;
    for (int y = 240 - 20; y <= 240 + 20; ++y, ++rows) {
      for (int x = 0; x < f.width; ++x) missing += f.depth_mm[static_cast<size_t>(y) * f.width + x] == 0;
    }
    return missing / rows;
  };
  const rig::Rig rig = BenchBelow(1.0, "basic");
  const double expected = rig.depth.intrinsics.fx * rig.depth.baseline_m * (1 / 0.9 - 1 / 1.0);
  const double without = missing_per_row(false), with = missing_per_row(true);
  std::cout << "[ figures  ] missing readings per row through a 10 cm block: " << without << " without the emitter's"
            << " shadow, " << with << " with it (expected " << expected << " more)\n";
  EXPECT_NEAR(with - without, expected, 1.5);
}

TEST_F(SimulatorTest, MixedPixelsReadBetweenABlockAndTheBench) {
  auto between = [&](const std::string& profile) {
    Simulator sim(BenchBelow(1.0, profile, true), *platform_);
    int n = 0;
    for (uint64_t frame = 0; frame < 3; ++frame) {
      const DepthFrame f = sim.RenderDepth(0.0, frame);
      for (uint16_t d : f.depth_mm) n += d > 910 && d < 990;  // 1 cm off both the top (900) and the bench
    }
    return n / 3.0;
  };
  const double basic = between("basic"), sl = between("structured_light");
  std::cout << "[ figures  ] readings between a block's top and the bench per frame: basic " << basic
            << ", structured light " << sl << "\n";
  EXPECT_LT(basic, 3);
  EXPECT_GT(sl, 20);
}

// ---- Noise tails, materials and the time-of-flight profile (docs/rig.md).

TEST_F(SimulatorTest, DepthNoiseHasTheNormalLawsTails) {
  // A plane at 1 m with 4 mm of axial noise alone: readings 18 mm or more off (beyond 4.375
  // sigma once rounded to the millimetre) as often as the normal law says, 1.2e-5 of them. A
  // table of 65 536 draws stopped near 4.3 sigma and gave none.
  rig::Rig rig = BenchBelow(1.0, "ideal");
  rig.depth.axial_a_m = 0.004;
  rig.depth.axial_b = 0;
  Simulator sim(rig, *platform_);
  double n = 0, far = 0;
  for (uint64_t frame = 0; frame < 10; ++frame) {
    const DepthFrame f = sim.RenderDepth(0.0, frame);
    for (uint16_t d : f.depth_mm) {
      if (d == 0) continue;
      ++n;
      far += std::abs(static_cast<int>(d) - 1000) >= 18;
    }
  }
  const double expected = n * std::erfc(4.375 / std::sqrt(2.0));
  std::cout << "[ figures  ] readings 4.4 sigma off or more: " << far << " of " << n << " (normal law " << expected
            << ")\n";
  EXPECT_GT(far, 0.6 * expected);
  EXPECT_LT(far, 1.5 * expected);
}

TEST_F(SimulatorTest, DarkAndSpecularSurfacesLoseTheirReadings) {
  // A 10 cm block below the sensor: its top reads when matte and grey; black (albedo 0.01, a
  // return of 0.012 below the profile's 0.02) or polished (specular 0.8, its top facing the
  // sensor saturates it) it does not. The bench around it reads in every case.
  auto top_and_bench = [&](const Eigen::Vector3d& albedo, double specular, const std::string& profile) {
    rig::Rig rig = BenchBelow(1.0, profile, true);
    rig.scene.parts[0].albedo = albedo;
    rig.scene.parts[0].specular = specular;
    Simulator sim(rig, *platform_);
    const DepthFrame f = sim.RenderDepth(0.0, 0);
    double top = 0, bench = 0;
    for (int y = 225; y < 255; ++y) {  // the top spans 64 px: its middle 30 x 30
      for (int x = 305; x < 335; ++x) top += f.depth_mm[static_cast<size_t>(y) * f.width + x] != 0;
      for (int x = 20; x < 50; ++x) bench += f.depth_mm[static_cast<size_t>(y) * f.width + x] != 0;
    }
    return std::pair{top / 900, bench / 900};
  };
  for (const std::string profile : {"structured_light", "tof"}) {
    const auto grey = top_and_bench({0.6, 0.6, 0.6}, 0, profile);
    const auto black = top_and_bench({0.01, 0.01, 0.01}, 0, profile);
    const auto shiny = top_and_bench({0.6, 0.6, 0.6}, 0.8, profile);
    std::cout << "[ figures  ] " << profile << ": the block's top reads " << grey.first << " (grey), " << black.first
              << " (black), " << shiny.first << " (polished); the bench " << grey.second << ", " << black.second << ", "
              << shiny.second << "\n";
    EXPECT_GT(grey.first, 0.95) << profile;
    EXPECT_LT(black.first, 0.01) << profile;
    EXPECT_LT(shiny.first, 0.01) << profile;
    for (const auto& r : {grey, black, shiny}) EXPECT_GT(r.second, 0.95) << profile;
  }
  const auto basic = top_and_bench({0.01, 0.01, 0.01}, 0.8, "basic");  // the basic twin has no materials
  EXPECT_GT(basic.first, 0.95);
}

TEST_F(SimulatorTest, TimeOfFlightNoiseFollowsTheLightItGetsBack) {
  // A plane at 1 m, straight below: sigma = tof_noise / sqrt(albedo x cos / z^2), from the
  // difference of two frames (the wiggling is fixed and cancels). A bench 4x darker: 2x the noise.
  auto sigma_mm = [&](double albedo) {
    rig::Rig rig = BenchBelow(1.0, "tof");
    rig.scene.bench_albedo = {albedo, albedo, albedo};
    Simulator sim(rig, *platform_);
    const DepthFrame a = sim.RenderDepth(0.0, 1), b = sim.RenderDepth(0.0, 2);
    double s2 = 0;
    int n = 0;
    for (int y = 200; y < 280; ++y) {
      for (int x = 280; x < 360; ++x) {
        const size_t i = static_cast<size_t>(y) * a.width + x;
        if (!a.depth_mm[i] || !b.depth_mm[i]) continue;
        const double d = static_cast<double>(a.depth_mm[i]) - b.depth_mm[i];
        s2 += d * d, ++n;
      }
    }
    return std::sqrt(std::max(s2 / n / 2 - 1.0 / 12, 0.0));  // less the millimetre rounding
  };
  const double bright = sigma_mm(0.8), dark = sigma_mm(0.2);
  const double expected = 1000 * rig::Rig().depth.tof_noise_m;  // basic: no time-of-flight noise
  EXPECT_EQ(expected, 0);
  rig::DepthDevice tof;
  tof.ApplyProfile("tof");
  const double at_08 = 1000 * tof.tof_noise_m / std::sqrt(0.8);
  std::cout << "[ figures  ] time of flight at 1 m: sd " << bright << " mm on albedo 0.8 (model " << at_08 << "), "
            << dark << " mm on 0.2 (ratio " << dark / bright << ", model 2)\n";
  EXPECT_NEAR(bright, at_08, 0.15 * at_08);
  EXPECT_NEAR(dark / bright, 2.0, 0.3);
}

TEST_F(SimulatorTest, TimeOfFlightWigglesWithDistance) {
  // The mean reading of a plane (8 frames, the image's middle) against the truth, at distances a
  // quarter period apart: the wiggling's sine, wiggle x sin(2 pi z / (c / 8 f)).
  rig::DepthDevice tof;
  tof.ApplyProfile("tof");
  const double period = 299792458.0 / (8 * tof.modulation_mhz * 1e6);
  for (double z : {1.0, 1.0 + period / 4, 1.0 + period / 2}) {
    rig::Rig rig = BenchBelow(z, "tof");
    rig.depth.tof_noise_m = 0.0015;  // dither the millimetre rounding
    Simulator sim(rig, *platform_);
    double sum = 0;
    int n = 0;
    for (uint64_t frame = 0; frame < 8; ++frame) {
      const DepthFrame f = sim.RenderDepth(0.0, frame);
      for (int y = 230; y < 250; ++y) {
        for (int x = 310; x < 330; ++x) {
          const uint16_t d = f.depth_mm[static_cast<size_t>(y) * f.width + x];
          if (d) sum += d - 1000 * z, ++n;
        }
      }
    }
    const double model = 1000 * tof.wiggle_m * std::sin(2 * M_PI * z / period);
    std::cout << "[ figures  ] wiggling at " << z << " m: " << sum / n << " mm (model " << model << ")\n";
    EXPECT_NEAR(sum / n, model, 0.25);
  }
}

TEST_F(SimulatorTest, TimeOfFlightMultipathReadsAConcaveCornerFarther) {
  // Seen from the side, the bench just in front of a block's wall gets the sensor's light also by
  // way of the wall, and reads farther; the open bench does not. The simulator's error (the same
  // frames with multipath on and off) against a quadrature of one bounce over the true wall.
  const std::string cube = test::OutputDir() + "/multipath_block.glb";
  SaveGlb(cube,
          MakeMesh({Transformed(MakeBox({0.1f, 0.1f, 0.1f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.05f)))}));
  auto frames = [&](double multipath) {
    rig::Rig rig = BenchBelow(1.0, "tof");
    rig.depth.workbench_from_device = LookAt({0.45, 0, 1.0}, {0.06, 0, 0}, {0, 1, 0});
    rig.depth.multipath = multipath;
    rig.depth.wiggle_m = 0;
    rig.scene.bench_albedo = {0.6, 0.6, 0.6};
    rig.scene.parts.push_back({"block", cube, 1.0, {0.8, 0.8, 0.8}, Pose()});
    Simulator sim(rig, *platform_);
    std::vector<DepthFrame> out;
    for (uint64_t frame = 0; frame < 16; ++frame) out.push_back(sim.RenderDepth(0.0, frame));
    return std::pair{rig, out};
  };
  const auto [rig, on] = frames(1.0);
  const auto off = frames(0.0).second;
  // The mean depth error over 16 frames in a 6 x 6 px patch around the bench point at (x, 0).
  auto error_mm = [&](double x) {
    const Eigen::Vector3d p(x, 0, 0);
    const Eigen::Vector2d px = rig.depth.intrinsics.Project(rig.depth.workbench_from_device.Inverse() * p);
    double sum = 0;
    int n = 0;
    for (size_t k = 0; k < on.size(); ++k) {
      for (int y = static_cast<int>(px.y()) - 3; y < static_cast<int>(px.y()) + 3; ++y) {
        for (int u = static_cast<int>(px.x()) - 3; u < static_cast<int>(px.x()) + 3; ++u) {
          const size_t i = static_cast<size_t>(y) * on[k].width + u;
          if (on[k].depth_mm[i] && off[k].depth_mm[i]) sum += on[k].depth_mm[i] - off[k].depth_mm[i], ++n;
        }
      }
    }
    return sum / std::max(n, 1);
  };
  // One bounce off the wall x = 0.05 (normal +x, albedo 0.8) onto the bench point, by quadrature.
  auto quadrature_mm = [&](double x) {
    const Eigen::Vector3d s = rig.depth.workbench_from_device.translation(), p(x, 0, 0);
    const double per_m = 2 * M_PI * rig.depth.modulation_mhz * 1e6 / 299792458.0;
    const double rp = (s - p).norm();
    double re = (s - p).normalized().z() / (rp * rp), im = 0;
    const double h = 0.001;
    for (double wy = -0.05 + h / 2; wy < 0.05; wy += h) {
      for (double wz = h / 2; wz < 0.1; wz += h) {
        const Eigen::Vector3d q(0.05, wy, wz), v = q - p;
        const double rq = (s - q).norm(), d = v.norm();
        const double lit = (s - q).normalized().x() / (rq * rq);  // the sensor's light on the wall
        const double e = 0.8 / M_PI * lit * h * h * (v.z() / d) * (-v.x() / d) / (d * d);
        if (lit <= 0 || e <= 0) continue;
        const double path = rq + d - rp;
        re += e * std::cos(per_m * path), im += e * std::sin(per_m * path);
      }
    }
    const double depth_along_ray = (rig.depth.workbench_from_device.Inverse() * p).z() / rp;
    return 1000 * std::atan2(im, re) / per_m / 2 * depth_along_ray;
  };
  for (double gap : {0.015, 0.03}) {
    const double sim_mm = error_mm(0.05 + gap), model_mm = quadrature_mm(0.05 + gap);
    std::cout << "[ figures  ] multipath " << 100 * gap << " cm in front of a wall: " << sim_mm
              << " mm (one-bounce quadrature " << model_mm << " mm)\n";
    EXPECT_GT(model_mm, 0.3);
    EXPECT_NEAR(sim_mm, model_mm, 0.2 * model_mm);
  }
  const double open = error_mm(0.25);
  std::cout << "[ figures  ] multipath on the open bench: " << open << " mm\n";
  EXPECT_LT(std::abs(open), 0.1);
}

// ---- The assembling twin (issue #11): parts start in bins, the operator's hand carries them.

// The height (workbench z) the depth sensor reads where it sees `p`: the median of the 5 x 5
// pixels around p's image, back-projected with the devices as drawn. NaN without readings.
double HeightSeenAt(const DepthFrame& f, const rig::Rig& rig, const Eigen::Vector3d& p) {
  const PinholeCamera& k = rig.depth.intrinsics;
  const Pose& workbench_from_depth = rig.depth.workbench_from_device;
  const Eigen::Vector2d px = k.Project(workbench_from_depth.Inverse() * p);
  std::vector<double> z;
  for (int dy = -2; dy <= 2; ++dy) {
    for (int dx = -2; dx <= 2; ++dx) {
      const int x = static_cast<int>(std::lround(px.x())) + dx, y = static_cast<int>(std::lround(px.y())) + dy;
      if (x < 0 || y < 0 || x >= f.width || y >= f.height) continue;
      const uint16_t mm = f.depth_mm[static_cast<size_t>(y) * f.width + x];
      const auto ray = k.Unproject({x, y});
      if (mm == 0 || !ray) continue;
      z.push_back((workbench_from_depth * (*ray / ray->z() * (mm / 1000.0))).z());
    }
  }
  if (z.empty()) return std::nan("");
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return z[z.size() / 2];
}

TEST_F(SimulatorTest, TheOperatorsHandCarriesAPartFromItsBinOntoTheAssembly) {
  const std::string demo = test::SourceDir() + "/content/demo/";
  rig::Rig rig = rig::AsDrawn(rig::WithOnlyTheBoard(rig::LoadRig("sim")));
  ASSERT_TRUE(rig.depth.ApplyProfile("ideal"));
  const Pose housing = Pose::FromEulerXyz(0, 0, 20 * M_PI / 180, {0.0, 0.20, 0.0});
  rig::SimBin bin;
  bin.name = "left";
  bin.workbench_from_bin = Pose::FromEulerXyz(0, 0, 0, {-0.30, 0.05, 0.0});
  rig.scene.bins.push_back(bin);
  rig.scene.parts.push_back({"housing", demo + "gearbox_housing.glb", 1.0, {0.6, 0.6, 0.62}, housing});
  // The bearing is drawn where it sits on the housing's boss (the housing's frame): in the bin
  // it lies upside down, 2 cm right of the bin's centre.
  rig::SimPart bearing{
      "bearing", demo + "parts/bearing.glb", 1.0, {0.7, 0.7, 0.72}, Pose::FromEulerXyz(M_PI, 0, 0, {0.02, 0.0, 0.0})};
  bearing.in_bin = "left";
  rig.scene.parts.push_back(bearing);
  Simulator sim(rig, *platform_);

  // In the bin: upside down, its lowest point on the floor, its footprint's middle at the offset.
  const Mesh mesh = LoadMesh(demo + "parts/bearing.glb");
  const Pose start = sim.PartPose("bearing");
  auto bounds = [&](const Pose& pose) {
    Eigen::AlignedBox3d box;
    for (const MeshPrimitive& p : mesh.primitives)
      for (const Eigen::Vector3f& v : p.positions) box.extend(pose * v.cast<double>());
    return box;
  };
  const Eigen::AlignedBox3d box = bounds(start);
  EXPECT_NEAR(box.min().z(), bin.wall_m, 1e-9);
  EXPECT_NEAR(box.center().x(), -0.28, 1e-9);
  EXPECT_NEAR(box.center().y(), 0.05, 1e-9);
  EXPECT_LT((start.rotation() * Eigen::Vector3d::UnitZ()).z(), -0.999) << "upside down";

  rig::OperatorScript script;
  script.hand = {{0.0, {0.35, -0.25, 0.30}}, {1.0, {0.35, -0.25, 0.30}}, {8.0, {0.35, -0.25, 0.30}}};
  rig::Carry carry;
  carry.part = "bearing";
  carry.start_s = 1.0;
  carry.to = housing;  // onto the boss
  script.carries.push_back(carry);
  sim.Play(script);

  // Ground truth: in the bin until the grip, where it goes after the release, lifted between.
  EXPECT_LT(TranslationError(sim.PartPoseAt("bearing", carry.GripS() - 0.01), start), 1e-12);
  EXPECT_LT(TranslationError(sim.PartPoseAt("bearing", carry.ReleaseS() + 0.01), housing), 1e-12);
  EXPECT_LT(RotationErrorRad(sim.PartPoseAt("bearing", carry.EndS() + 5), housing), 1e-9);
  const double carried = carry.GripS() + carry.lift_s + 0.5 * carry.move_s;
  EXPECT_GT(bounds(sim.PartPoseAt("bearing", carried)).min().z(), 0.09) << "lifted 10 cm";
  EXPECT_LT(TranslationError(sim.PartPoseAt("housing", carried), housing), 1e-12) << "only the carried part moves";
  // The fingertip: on its own path before and after, at the part's top while it carries it.
  EXPECT_LT((*sim.FingertipAt(0.5) - Eigen::Vector3d(0.35, -0.25, 0.30)).norm(), 1e-9);
  EXPECT_LT((*sim.FingertipAt(carry.EndS() + 0.01) - Eigen::Vector3d(0.35, -0.25, 0.30)).norm(), 1e-3);
  const Eigen::Vector3d boss_top = housing * Eigen::Vector3d(0.02, 0.0, 0.07);  // where the bearing goes
  const Eigen::Vector3d bearing_top = housing * Eigen::Vector3d(0.02, 0.0, 0.082);
  EXPECT_LT((*sim.FingertipAt(carry.ReleaseS()) - bearing_top).norm(), 1e-6);

  // What the depth sensor sees: the bearing in the bin (its top 12 mm above the floor) and the
  // bare boss; then the bearing lifted with the finger on it; then the bearing on the boss and
  // the bin's floor bare. Read 11 mm behind the part's middle: the finger comes down at 45 degrees
  // from the operator's side, so the sensor behind the bench sees the part's far half.
  const Eigen::Vector3d in_bin(-0.28, 0.05 + 0.011, bin.wall_m + 0.012), bin_floor(-0.28, 0.061, bin.wall_m);
  const DepthFrame before = sim.RenderDepth(0.5, 0);
  EXPECT_NEAR(HeightSeenAt(before, rig, in_bin), bin.wall_m + 0.012, 0.002);
  EXPECT_NEAR(HeightSeenAt(before, rig, boss_top + Eigen::Vector3d(0, 0.011, 0)), 0.07, 0.002);
  const double lifted = carry.GripS() + carry.lift_s;  // still upside down, the finger on its top
  const DepthFrame during = sim.RenderDepth(lifted, 1);
  const Eigen::AlignedBox3d up = bounds(sim.PartPoseAt("bearing", lifted));
  const Eigen::Vector3d lifted_top(up.center().x(), up.center().y() + 0.011, up.max().z());
  EXPECT_NEAR(HeightSeenAt(during, rig, lifted_top), lifted_top.z(), 0.002);
  const DepthFrame after = sim.RenderDepth(carry.EndS() + 0.5, 2);
  EXPECT_NEAR(HeightSeenAt(after, rig, bin_floor), bin.wall_m, 0.002);
  EXPECT_NEAR(HeightSeenAt(after, rig, bearing_top + Eigen::Vector3d(0, 0.011, 0)), 0.082, 0.002);
  std::cout << "[ figures  ] carried bearing: seen in the bin at " << HeightSeenAt(before, rig, in_bin) * 1000
            << " mm, on the boss at " << HeightSeenAt(after, rig, bearing_top + Eigen::Vector3d(0, 0.011, 0)) * 1000
            << " mm (true 16 and 82)\n";

  // For a look: the camera's view while the bearing is carried (test output).
  SavePng(test::OutputDir() + "/carry_camera.png", sim.RenderCamera({}, carried, 0).frame.image);

  // A script the twin cannot play.
  rig::OperatorScript bad = script;
  bad.carries.push_back(carry);
  bad.carries.back().start_s = carry.EndS() - 0.1;
  EXPECT_THROW(sim.Play(bad), InputError) << "overlapping carries";
  bad = script;
  bad.carries[0].part = "gear";
  EXPECT_THROW(sim.Play(bad), InputError) << "a part the twin lacks";
}

TEST_F(SimulatorTest, DeterministicForASeedAndRecordedSequencesReplayBitExact) {
  rig::Rig rig = rig::LoadRig("sim");
  Simulator sim(rig, *platform_);
  const Image off;
  const CameraShot a = sim.RenderCamera(off, 0.5, 7), b = sim.RenderCamera(off, 0.5, 7),
                   c = sim.RenderCamera(off, 0.5, 8);
  EXPECT_EQ(a.frame.image.rgba, b.frame.image.rgba);
  EXPECT_NE(a.frame.image.rgba, c.frame.image.rgba) << "another frame has other noise";
  const std::string folder = test::OutputDir() + "/recording";
  std::filesystem::remove_all(folder);
  std::vector<DepthFrame> depth;
  std::vector<ColorFrame> color;
  {
    Recorder rec(folder);
    auto source = MakeSimSource(sim);
    for (int i = 0; i < 4; ++i) {
      depth.push_back(*source->NextDepth());
      rec.Write(depth.back());
    }
    color.push_back(*source->NextColor());
    rec.Write(color.back());
  }
  auto replay = OpenReplay(folder);
  for (const DepthFrame& d : depth) {
    const auto r = replay->NextDepth();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->depth_mm, d.depth_mm);
    EXPECT_EQ(r->index, d.index);
    EXPECT_EQ(r->timestamp_s, d.timestamp_s);
    EXPECT_EQ(r->intrinsics.fx, d.intrinsics.fx);
  }
  EXPECT_FALSE(replay->NextDepth()) << "the replay ends";
  const auto rc = replay->NextColor();
  ASSERT_TRUE(rc);
  EXPECT_EQ(rc->image.rgba, color[0].image.rgba);
  // The scripted finger moves: frames at other times differ where it is.
  EXPECT_NE(depth[0].depth_mm, sim.RenderDepth(1.5, 0).depth_mm);
}

}  // namespace
}  // namespace sar::sim

namespace sar::sim {
namespace {

// Turned over between two scan passes: a box turns upside down and rests on its old top; a house
// cannot rest on its ridge, so it is laid on its side.
TEST(TurnedOver, RestsOnTheBenchWithItsCentroidOverItsFoot) {
  auto lowest = [](const Mesh& m, const Pose& p) {
    double low = 1e9;
    for (const MeshPrimitive& prim : m.primitives) {
      for (const auto& v : prim.positions) low = std::min(low, (p * v.cast<double>()).z());
    }
    return low;
  };
  const Mesh box =
      MakeMesh({Transformed(MakeBox({0.1f, 0.06f, 0.04f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.02f)))});
  std::string how;
  const Pose over = TurnedOver(box, &how);
  EXPECT_NE(how.find("upside down"), std::string::npos) << how;
  EXPECT_NEAR(lowest(box, over), 0, 1e-6);
  EXPECT_LT((over.rotation() * Eigen::Vector3d::UnitZ() - Eigen::Vector3d(0, 0, -1)).norm(), 1e-9);
  EXPECT_LT((over * Eigen::Vector3d(0, 0, 0.02)).head<2>().norm(), 1e-6) << "the centroid over the centre";

  // A house: the box with a roof whose ridge runs along x. Upside down it would stand on the
  // ridge, so it is laid on a side wall.
  const Eigen::Affine3f roof_at = Eigen::Translation3f(0, 0, 0.04f + 0.0175f) *
                                  Eigen::AngleAxisf(-static_cast<float>(M_PI) / 2, Eigen::Vector3f::UnitY());
  const Mesh c = MakeMesh({box.primitives[0], Transformed(MakeCylinder(0.035f, 0.1f, 3), roof_at)});
  const Pose laid = TurnedOver(c, &how);
  EXPECT_NE(how.find("on its side"), std::string::npos) << how;
  EXPECT_NEAR(lowest(c, laid), 0, 1e-6);
}

// Laid as the scanner asked: a box asked to lie 6 degrees off its +x end is given a quarter
// turn about its own y, flat on that end, the centroid over the centre; a box turned 30 degrees
// in its frame has no axis near the turn asked for, and settles onto the face it meets.
TEST(LaidAsAsked, SetsThePartOnItsRestNearestTheOneAsked) {
  const Eigen::Vector3d off = Eigen::AngleAxisd(6 * M_PI / 180, Eigen::Vector3d::UnitY()) * Eigen::Vector3d::UnitX();
  for (const float yaw_deg : {0.0f, 30.0f}) {
    const Eigen::AngleAxisf yaw(yaw_deg * static_cast<float>(M_PI) / 180, Eigen::Vector3f::UnitZ());
    const Mesh box = MakeMesh({Transformed(MakeBox({0.1f, 0.06f, 0.04f}), yaw * Eigen::Translation3f(0, 0, 0.02f))});
    const Eigen::Vector3d end = yaw.cast<double>() * Eigen::Vector3d::UnitX(), asked = yaw.cast<double>() * off;
    std::string how;
    const Pose laid = LaidAsAsked(box, asked, &how);
    EXPECT_NE(how.find(yaw_deg == 0 ? "as asked, turned about its own axes, 6 degrees" : "as asked, 6 degrees"),
              std::string::npos)
        << how;
    // The end points down, flat on the bench: its four corners at z = 0.
    EXPECT_LT((laid.rotation() * end - Eigen::Vector3d(0, 0, -1)).norm(), 1e-6) << yaw_deg;
    int on_bench = 0;
    for (const auto& v : box.primitives[0].positions) on_bench += std::abs((laid * v.cast<double>()).z()) < 1e-6;
    EXPECT_EQ(on_bench, 12) << "the end's 4 corners, each on three faces of the box";
    EXPECT_LT((laid * Eigen::Vector3d(0, 0, 0.02)).head<2>().norm(), 1e-6) << "the centroid over the centre";
  }
}

}  // namespace
}  // namespace sar::sim
