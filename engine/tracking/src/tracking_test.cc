// Finding and tracking parts on the simulated rig's depth sensor (Kinect noise, docs/rig.md):
// three meshes x 50 random poses against ground truth, the seed's occlusion scenario, bad input.
#include "sar/tracking/tracking.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <sstream>

#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/core/stats.h"
#include "sar/core/yaml.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::tracking {
namespace {

struct PartCase {
  std::string name, path;
  Pose upright;  ///< mesh frame -> standing on the bench at the origin
};

std::vector<PartCase> Parts() {
  const std::string demo = test::SourceDir() + "/content/demo/";
  const std::string bunny = "/usr/share/doc/opencv-doc/examples/viz/data/bunny.ply";  // the Stanford bunny (opencv-doc)
  // The bunny is y-up with its feet near y = 0.03: stand it up on z = 0.
  Eigen::AlignedBox3f b = LoadMesh(bunny).Bounds();
  const Pose up = Pose::FromEulerXyz(M_PI / 2, 0, 0, {0, 0, 0});
  const double min_z = b.min().y();  // y becomes z
  return {{"housing", demo + "gearbox_housing.glb", Pose()},
          {"gearbox", demo + "parts/gearbox_assembled.glb", Pose()},
          {"bunny", bunny, Pose(Eigen::Quaterniond::Identity(), {0, 0, -min_z}) * up}};
}

rig::Rig RigWith(const std::string& mesh) {
  rig::Rig rig = devices::LoadCalibratedRig("sim");
  rig.scene.hand.clear();
  rig.scene.parts.clear();
  if (!mesh.empty()) {
    rig::SimPart p;
    p.name = "part";
    p.mesh = mesh;
    p.albedo = {0.6, 0.6, 0.62};
    rig.scene.parts.push_back(p);
  }
  return rig;
}

// The twin's sensor read as the runtime reads it: corrected by the calibration's measured depth
// error (devices::OpenDepthSource does the same).
DepthFrame ReadDepth(sim::Simulator& sim, const rig::Rig& rig, double t_s, uint64_t frame) {
  DepthFrame f = sim.RenderDepth(t_s, frame);
  devices::CorrectDepth(rig, &f);
  return f;
}

double AngleDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.RotationMatrix().transpose() * b.RotationMatrix()).angle() * 180 / M_PI;
}

// Errors of published poses against the truth, and how many were more than 5 mm or 5 deg off.
struct PoseErrors {
  std::vector<double> t, r, yaw, tilt;  // m; deg: the whole rotation, about the vertical, the tilt
  int wrong = 0;
  void Add(const Pose& estimate, const Pose& truth, const Eigen::Vector3d& centre) {
    const double te = (estimate * centre - truth * centre).norm();
    const Eigen::AngleAxisd d(estimate.RotationMatrix() * truth.RotationMatrix().transpose());
    if (!(te < 0.005 && d.angle() < 5 * M_PI / 180)) {
      ++wrong;
      return;
    }
    t.push_back(te);
    r.push_back(d.angle() * 180 / M_PI);
    yaw.push_back(std::abs(d.axis().z()) * d.angle() * 180 / M_PI);
    tilt.push_back(d.axis().head<2>().norm() * d.angle() * 180 / M_PI);
  }
  std::string Describe() const {
    std::ostringstream os;
    os << "median " << 1000 * Percentile(t, 0.5) << " mm / " << Percentile(r, 0.5) << " deg (about the vertical "
       << Percentile(yaw, 0.5) << ", tilt " << Percentile(tilt, 0.5) << "), p95 " << 1000 * Percentile(t, 0.95)
       << " mm / " << Percentile(r, 0.95) << " deg; more than 5 mm or 5 deg off: " << wrong;
    return os.str();
  }
};

// Each pose: the search on one frame, then the part tracked at rest for a third of a second
// (10 frames at 30 fps, each with its own noise): the pose the operator sees once it settles.
TEST(Tracking, FindsThreePartsIn50RandomPosesEach) {
  auto platform = gfx::CreatePlatform();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-0.12, 0.12), uy(0.10, 0.30), yaw(-M_PI, M_PI);
  const std::string cache = test::OutputDir() + "/model_cache";
  std::filesystem::create_directories(cache);
  for (const PartCase& pc : Parts()) {
    const rig::Rig rig = RigWith(pc.path);
    sim::Simulator sim(rig, *platform);
    const Mesh mesh = LoadMesh(pc.path);
    TrackerOptions options;
    options.model.up_in_model = registration::ModelOptions::UpFrom(pc.upright);
    const auto model = registration::Model::Prepare(mesh, 1.0, options.model, cache);
    const Eigen::Vector3d centre = model->bounds().center().cast<double>();
    std::vector<double> seconds;
    PoseErrors search, settled;
    int found = 0, settled_valid = 0;
    const int poses = 50, frames = 10;
    for (int i = 0; i < poses; ++i) {
      const Pose truth = Pose::FromEulerXyz(0, 0, yaw(rng), {ux(rng), uy(rng), 0}) * pc.upright;
      sim.SetPartPose("part", truth);
      PartTracker tracker(model, rig.depth.intrinsics, rig.depth.workbench_from_device, options);
      for (int k = 0; k < frames; ++k) {
        const double t = k / 30.0;
        const PoseEstimate e = tracker.Update(ReadDepth(sim, rig, t, static_cast<uint64_t>(i * frames + k)));
        if (k == 0) {
          seconds.push_back(e.seconds);
          const int wrong = search.wrong;
          if (e.valid) ++found, search.Add(e.workbench_from_part, truth, centre);
          if (search.wrong > wrong)
            std::cout << "[ wrong    ] " << pc.name << " pose " << i << ": "
                      << 1000 * (e.workbench_from_part * centre - truth * centre).norm() << " mm off, inliers "
                      << e.inlier_fraction << ", coverage " << e.coverage << ", confidence " << e.confidence << "\n";
          if (!e.valid && std::getenv("SAR_TRACKING_DEBUG"))
            std::cout << pc.name << " " << i << ": " << e.reason << "\n";
        }
        if (k == frames - 1 && e.valid) ++settled_valid, settled.Add(e.workbench_from_part, truth, centre);
      }
    }
    ASSERT_FALSE(search.t.empty() || settled.t.empty()) << pc.name;
    std::cout << "[ figures  ] " << pc.name << ": found " << found << "/" << poses << " by the search, "
              << search.Describe() << "; initial alignment " << 1000 * Percentile(seconds, 0.5) << " ms median, "
              << 1000 * Percentile(seconds, 0.95) << " ms p95\n"
              << "[ figures  ] " << pc.name << ": after " << frames << " frames at rest, " << settled_valid << "/"
              << poses << " published, " << settled.Describe() << "\n";
    // Issue #5's targets, on every part: >= 95 % found (rounded down: 47 of 50), median <= 1 mm
    // and 0.5 deg, p95 <= 2 mm, on the settled pose. A single frame's search is held to its
    // measured figures: its tilt is the noise of one frame. Issue #10's: a published pose more
    // than 5 mm off in at most 0.5 % of frames: none of these 150. The gearbox's cover twin (the
    // cover matched turned, 28 mm off, confidence 0.57) was published for 1 of 50 poses until an
    // unsure search (below 0.7) got a second opinion from another random sequence.
    EXPECT_GE(found, poses * 95 / 100) << pc.name;
    EXPECT_GE(settled_valid, poses * 95 / 100) << pc.name;
    EXPECT_EQ(search.wrong, 0) << pc.name;
    EXPECT_EQ(settled.wrong, 0) << pc.name;
    EXPECT_LE(Percentile(search.t, 0.5), 0.001) << pc.name;
    EXPECT_LE(Percentile(search.r, 0.5), 0.85) << pc.name;  // one frame's tilt: 0.53-0.74 deg on the default twin
    EXPECT_LE(Percentile(search.t, 0.95), 0.002) << pc.name;
    EXPECT_LE(Percentile(settled.t, 0.5), 0.001) << pc.name;
    EXPECT_LE(Percentile(settled.r, 0.5), 0.5) << pc.name;
    EXPECT_LE(Percentile(settled.t, 0.95), 0.002) << pc.name;
    // Its speed is printed above and measured by tests/tracking_bench, not asserted: a timed
    // unit test fails on a loaded machine (0.7 s median with a build beside it) and proves nothing.
  }
}

// The smoother on made-up sequences at 30 fps: at rest it removes most of each frame's noise, on
// the move it lags by less than its reset, and a jump replaces the pose at once.
TEST(PoseSmoother, AveragesARestingPartFollowsAMovingOneAndJumps) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d centre(0, 0, 0.03);
  const Pose rest = Pose::FromEulerXyz(0, 0, 0.4, {0.05, 0.2, 0});
  auto noisy = [&](const Pose& p) {  // 0.4 mm and 0.5 deg per frame, as the structured-light twin's fits
    const Eigen::Vector3d w(n(rng), n(rng), n(rng));
    return p * Pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * M_PI / 180 * w.norm() / std::sqrt(3.0), w.normalized())),
                    0.0004 / std::sqrt(3.0) * Eigen::Vector3d(n(rng), n(rng), n(rng)));
  };
  auto angle = [](const Pose& a, const Pose& b) { return a.rotation().angularDistance(b.rotation()) * 180 / M_PI; };
  PoseSmoother s({}, centre);
  std::vector<double> raw_t, raw_r, t_err, r_err;
  for (int k = 0; k < 300; ++k) {
    const Pose raw = noisy(rest);
    const Pose out = s.Add(raw, k / 30.0);
    if (k < 30) continue;  // settling
    raw_t.push_back((raw * centre - rest * centre).norm()), raw_r.push_back(angle(raw, rest));
    t_err.push_back((out * centre - rest * centre).norm()), r_err.push_back(angle(out, rest));
  }
  EXPECT_LT(Percentile(t_err, 0.5), 0.5 * Percentile(raw_t, 0.5));
  EXPECT_LT(Percentile(r_err, 0.5), 0.5 * Percentile(raw_r, 0.5));
  std::cout << "[ figures  ] at rest: " << 1000 * Percentile(raw_t, 0.5) << " mm / " << Percentile(raw_r, 0.5)
            << " deg per frame -> " << 1000 * Percentile(t_err, 0.5) << " mm / " << Percentile(r_err, 0.5) << " deg\n";

  // Slid at 5 cm/s for 2 s: the smoothed centre trails the true one by less than the reset (3 mm).
  double worst = 0;
  for (int k = 0; k < 60; ++k) {
    const double t = 10.0 + k / 30.0;
    const Pose truth = Pose(Eigen::Quaterniond::Identity(), {0.05 * (t - 10.0), 0, 0}) * rest;
    const Pose out = s.Add(noisy(truth), t);
    worst = std::max(worst, (out * centre - truth * centre).norm());
  }
  EXPECT_LT(worst, 0.0035);
  std::cout << "[ figures  ] sliding at 5 cm/s: the smoothed centre at most " << 1000 * worst << " mm from the truth\n";

  // Picked up and put down 2 cm away: the next pose is the fit itself.
  const Pose moved = Pose(Eigen::Quaterniond::Identity(), {0, 0.02, 0}) * rest;
  EXPECT_LT((s.Add(moved, 12.1) * centre - moved * centre).norm(), 1e-9);
}

// The seed's scenario: tracked, occluded by the hand (tracked on under it, or lost), moved and
// turned 90 degrees, found again.
// The seed's scenario on the housing (a flat hand over it looks much like its top face: found by
// `sar track --move`) and on the bunny.
class Occlusion : public ::testing::TestWithParam<int> {};

TEST_P(Occlusion, TracksOnUnderAHandAndFindsTheMovedPart) {
  auto platform = gfx::CreatePlatform();
  const PartCase pc = Parts()[GetParam()];
  rig::Rig rig = RigWith(pc.path);
  rig::SimPart hand;  // a flat hand, 10 x 9 cm, hovering 6 cm over the part
  hand.name = "hand";
  hand.mesh = test::OutputDir() + "/hand.glb";
  SaveGlb(hand.mesh, MakeMesh({MakeBox({0.10f, 0.09f, 0.02f})}));
  hand.albedo = {0.75, 0.58, 0.48};
  hand.workbench_from_object = Pose(Eigen::Quaterniond::Identity(), {1.0, 1.0, 0.5});  // away
  rig.scene.parts.push_back(hand);
  sim::Simulator sim(rig, *platform);
  TrackerOptions options;
  options.model.up_in_model = registration::ModelOptions::UpFrom(pc.upright);
  const auto model = registration::Model::Prepare(LoadMesh(pc.path), 1.0, options.model);
  PartTracker tracker(model, rig.depth.intrinsics, rig.depth.workbench_from_device, options);
  const Eigen::Vector3d centre = model->bounds().center().cast<double>();
  Pose truth = Pose::FromEulerXyz(0, 0, 0.3, {0.0, 0.2, 0}) * pc.upright;
  sim.SetPartPose("part", truth);
  uint64_t frame = 0;
  for (int i = 0; i < 5; ++i) {
    const PoseEstimate e = tracker.Update(ReadDepth(sim, rig, i / 30.0, frame++));
    ASSERT_TRUE(e.valid) << i << ": " << e.reason;
  }
  EXPECT_EQ(tracker.last().state, TrackState::kTracking);
  EXPECT_LT((tracker.last().workbench_from_part * centre - truth * centre).norm(), 0.002);
  // The hand covers the part; the part is moved and turned meanwhile.
  sim.SetPartPose("hand", Pose(Eigen::Quaterniond::Identity(), {0.0, 0.2, 0.11}));
  int published = 0;
  for (int i = 0; i < 5; ++i) {
    const PoseEstimate e = tracker.Update(ReadDepth(sim, rig, 0.2 + i / 30.0, frame++));
    // While covered, never a wrong pose: one that is published is right (the hand's readings, in
    // front of the part, count neither for nor against it), or the loss is reported.
    if (e.valid) {
      ++published;
      EXPECT_LT((e.workbench_from_part * centre - truth * centre).norm(), 0.005);
    }
  }
  std::cout << "[ figures  ] under the hand: " << published << " of 5 updates published\n";
  // The hand's readings, above the part or beside it, say nothing about its pose: tracking goes
  // on (counted against it, they made the tracker report the part lost).
  EXPECT_GE(published, 3);
  truth = Pose::FromEulerXyz(0, 0, 0.3 + M_PI / 2, {0.08, 0.26, 0}) * pc.upright;
  sim.SetPartPose("part", truth);
  sim.SetPartPose("hand", Pose(Eigen::Quaterniond::Identity(), {1.0, 1.0, 0.5}));
  PoseEstimate e;
  for (int i = 0; i < 5 && !(e.valid && e.state == TrackState::kTracking); ++i) {
    e = tracker.Update(ReadDepth(sim, rig, 1.0 + i / 30.0, frame++));
    std::cout << "[ figures  ] after the move: " << ToString(e.state) << (e.valid ? " (valid)" : "") << " " << e.reason
              << "\n";
  }
  ASSERT_TRUE(e.valid);
  EXPECT_LT((e.workbench_from_part * centre - truth * centre).norm(), 0.002);
  EXPECT_LT(AngleDeg(e.workbench_from_part, truth), 1.0);
}

INSTANTIATE_TEST_SUITE_P(Parts, Occlusion, ::testing::Values(0, 2));

TEST(Tracking, AbsentPartsEmptyFramesAndEmptyRegionsAreLostNotGuessed) {
  auto platform = gfx::CreatePlatform();
  TrackerOptions options;
  const auto model = registration::Model::Prepare(LoadMesh(Parts()[0].path), 1.0, options.model);
  // No part on the bench.
  const rig::Rig rig = RigWith("");
  sim::Simulator sim(rig, *platform);
  PartTracker tracker(model, rig.depth.intrinsics, rig.depth.workbench_from_device, options);
  for (int i = 0; i < 3; ++i) {
    const PoseEstimate e = tracker.Update(ReadDepth(sim, rig, i / 30.0, static_cast<uint64_t>(i)));
    EXPECT_FALSE(e.valid) << e.reason;
    EXPECT_FALSE(e.reason.empty());
  }
  // A frame with no valid reading at all.
  DepthFrame empty = ReadDepth(sim, rig, 0.0, 9);
  std::fill(empty.depth_mm.begin(), empty.depth_mm.end(), 0);
  PoseEstimate e = tracker.Update(empty);
  EXPECT_FALSE(e.valid);
  EXPECT_EQ(e.state, TrackState::kLost);
  EXPECT_NE(e.reason.find("no depth readings"), std::string::npos) << e.reason;
  // A region nobody looks at.
  TrackerOptions away = options;
  away.preprocess.region = Eigen::AlignedBox3d(Eigen::Vector3d(5, 5, 0.01), Eigen::Vector3d(6, 6, 0.5));
  PartTracker blind(model, rig.depth.intrinsics, rig.depth.workbench_from_device, away);
  EXPECT_FALSE(blind.Update(ReadDepth(sim, rig, 0.0, 10)).valid);
  // A frame from another sensor size: lost, no crash.
  DepthFrame small;
  small.width = 4, small.height = 4;
  small.depth_mm.assign(16, 1000);
  EXPECT_FALSE(tracker.Update(small).valid);
  // A mesh without faces.
  Mesh none;
  none.source = "empty.ply";
  EXPECT_THROW(registration::Model::Prepare(none, 1.0, options.model), InputError);
}

TEST(TrackerOptions, LoadFromYamlWithTheFileLineAndKeyOfAMistake) {
  const TrackerOptions o = LoadTrackerOptions(
      YamlNode::Parse("preprocess: {region_min: [-0.1, 0.0, 0.01], region_max: [0.1, 0.2, 0.3], target_points: 2000}\n"
                      "track: {max_distance_m: 0.05, symmetric_weight: 0.5}\n"
                      "support_z_m: 0.02\n",
                      "tracker.yaml"));
  EXPECT_EQ(o.preprocess.target_points, 2000);
  EXPECT_DOUBLE_EQ(o.preprocess.region.min().z(), 0.01);
  EXPECT_DOUBLE_EQ(o.track.max_distance_m, 0.05);
  EXPECT_DOUBLE_EQ(o.track.symmetric_weight, 0.5);
  EXPECT_DOUBLE_EQ(o.support_z_m, 0.02);
  EXPECT_EQ(o.recover.max_iterations, TrackerOptions().recover.max_iterations);  // untouched: the default
  try {
    LoadTrackerOptions(YamlNode::Parse("track:\n  max_distanse_m: 0.05\n", "tracker.yaml"));
    ADD_FAILURE() << "a misspelt key was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tracker.yaml:2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("max_distanse_m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadTrackerOptions(YamlNode::Parse("align: {min_inlier_fraction: 1.5}\n", "tracker.yaml")), InputError);
}

TEST(Tracking, ModelsAreCachedByContent) {
  const std::string cache = test::OutputDir() + "/model_cache_test";
  std::filesystem::remove_all(cache);
  std::filesystem::create_directories(cache);
  const Mesh mesh = LoadMesh(Parts()[0].path);
  const auto a = registration::Model::Prepare(mesh, 1.0, {}, cache);
  const auto b = registration::Model::Prepare(mesh, 1.0, {}, cache);
  EXPECT_FALSE(a->loaded_from_cache());
  EXPECT_TRUE(b->loaded_from_cache());
  EXPECT_EQ(a->points().size(), b->points().size());
  EXPECT_EQ(a->keypoint_count(), b->keypoint_count());
  EXPECT_TRUE(a->points()[17].isApprox(b->points()[17]));
  const auto c = registration::Model::Prepare(mesh, 0.5, {}, cache);  // other content key
  EXPECT_FALSE(c->loaded_from_cache());
}

}  // namespace
}  // namespace sar::tracking

namespace sar::tracking {
namespace {
TEST(Model, TheNearestPointGridFindsTheModelsOwnPoints) {
  const auto m =
      registration::Model::Prepare(LoadMesh(test::SourceDir() + "/content/demo/gearbox_housing.glb"), 1.0, {});
  int exact = 0, close = 0;
  for (size_t i = 0; i < m->points().size(); ++i) {
    const int n = m->Nearest(m->points()[i]);
    ASSERT_GE(n, 0) << i;
    exact += n == static_cast<int>(i);
    close += (m->points()[n] - m->points()[i]).norm() < 0.003;
  }
  std::cout << "[ figures  ] grid: " << exact << " exact, " << close << " within 3 mm of " << m->points().size()
            << "\n";
  EXPECT_GT(close, static_cast<int>(m->points().size()) * 99 / 100);
  // 3 cm off the surface still finds a point; far away none.
  EXPECT_GE(m->Nearest(m->points()[0] + Eigen::Vector3f(0, 0, 0.03f)), 0);
  EXPECT_EQ(m->Nearest(Eigen::Vector3f(5, 5, 5)), -1);
}
}  // namespace
}  // namespace sar::tracking

namespace sar::tracking {
namespace {
TEST(TrackingDebug, DISABLED_GearboxScoreAtTruth) {
  auto platform = gfx::CreatePlatform();
  const auto parts = Parts();
  for (int k : {0, 1}) {
    const rig::Rig rig = RigWith(parts[k].path);
    sim::Simulator sim(rig, *platform);
    TrackerOptions options;
    const auto model = registration::Model::Prepare(LoadMesh(parts[k].path), 1.0, options.model);
    const Pose truth = Pose::FromEulerXyz(0, 0, 0.5, {0.0, 0.2, 0});
    sim.SetPartPose("part", truth);
    registration::Preprocessor pre(rig.depth.intrinsics, rig.depth.workbench_from_device, options.preprocess);
    const registration::Cloud scene = pre.Run(ReadDepth(sim, rig, 0, 0));
    registration::IcpOptions none{true, 1e-9, 1, 1.0, 0.005};
    for (double flip : {0.0, M_PI}) {
      const Pose p = truth * Pose::FromEulerXyz(0, 0, flip, {0, 0, 0});
      registration::AlignReport r = registration::RefineIcp(*model, scene, p, none, options.align);
      registration::AlignReport icp = registration::RefineIcp(*model, scene, p, options.track, options.align);
      const Eigen::Vector3d c = model->bounds().center().cast<double>();
      std::cout << "centre error after icp " << 1000 * (icp.target_from_model * c - p * c).norm() << " mm, "
                << AngleDeg(icp.target_from_model, p) << " deg; dz "
                << 1000 * (icp.target_from_model.translation() - p.translation()).z() << " mm\n";
      std::cout << parts[k].name << " flip " << flip << ": " << scene.points.size() << " pts, inliers at pose "
                << r.inlier_fraction << " rmse " << r.rmse_m * 1000 << "; after icp " << icp.inlier_fraction
                << " moved " << (icp.target_from_model.translation() - p.translation()).norm() * 1000 << " mm\n";
    }
  }
}
}  // namespace
}  // namespace sar::tracking
