// Scans of the demo housing on the simulated rig (Kinect noise), with unknown sensor poses: the
// scanner segments, registers, closes the loop, fuses and meshes; checked against ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/gfx/platform.h"
#include "sar/recon/outline.h"
#include "sar/recon/scanner.h"
#include "sar/sim/scan_path.h"
#include "test_support.h"

namespace sar::recon {
namespace {

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}
double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

std::string HousingPath() { return test::SourceDir() + "/content/demo/gearbox_housing.glb"; }

Rig ScanRig(bool with_part) {
  Rig rig = LoadRig("sim");
  rig.scene.hand.clear();
  rig.scene.parts.clear();
  if (with_part) {
    SimPart part;
    part.name = "part";
    part.mesh = HousingPath();
    part.albedo = {0.7, 0.45, 0.2};
    rig.scene.parts.push_back(part);
  }
  return rig;
}

// Largest displacement of the part's box corners (part frame) as seen by the sensor, between two
// poses of the sensor in the part's frame (part_from_depth).
double CornerError(const Pose& a_pose, const Pose& b_pose, const Eigen::AlignedBox3f& box) {
  const Pose a = a_pose.Inverse(), b = b_pose.Inverse();
  double e = 0;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d p = box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>();
    e = std::max(e, ((a * p) - (b * p)).norm());
  }
  return e;
}

struct Truth {
  std::vector<Pose> part_from_depth;  ///< per capture
};

TEST(Scanner, ATurntableScanOfTheHousingClosesAndMeshesWatertight) {
  auto platform = gfx::CreatePlatform();
  Simulator sim(ScanRig(true), *platform);
  ScanPath path;
  path.part = "part";
  path.frames = 120;
  ScanOptions options;
  Scanner scanner(sim.rig().depth.intrinsics, options);
  scanner.SetColorCamera({sim.rig().camera.intrinsics, path.depth_from_camera});
  for (int k = 0; k < 3; ++k) scanner.AddBackground(CaptureEmptyScene(sim, path, k));
  Truth truth;
  // The true surface, and which of it any frame sees (no view sees inside the housing or under it).
  const Mesh truth_mesh = LoadMesh(HousingPath());
  std::vector<Eigen::Vector3f> ts, tn;
  SampleSurface(truth_mesh, 0.001, &ts, &tn);
  std::vector<bool> seen(ts.size(), false);
  const PinholeCamera& dk = sim.rig().depth.intrinsics;
  for (int k = 0; k <= path.frames; ++k) {
    // Colour every eighth frame: enough views for the vertex colours.
    const ScanCapture c = CaptureScan(sim, path, k, k % 8 == 0);
    truth.part_from_depth.push_back(c.workbench_from_part.Inverse() * c.workbench_from_depth);
    const ScanFrame& f = scanner.Add(c.depth, k % 8 == 0 ? &c.color : nullptr);
    EXPECT_TRUE(f.registered) << "frame " << k << ": " << f.reason;
    const Pose depth_from_part = truth.part_from_depth.back().Inverse();
    for (size_t i = 0; i < ts.size(); ++i) {
      if (seen[i]) continue;
      const Eigen::Vector3d p = depth_from_part * ts[i].cast<double>();
      if ((depth_from_part.rotation() * tn[i].cast<double>()).dot(p) >= 0) continue;
      const Eigen::Vector2d px = dk.Project(p);
      const int x = static_cast<int>(px.x()), y = static_cast<int>(px.y());
      if (x < 0 || y < 0 || x >= dk.width || y >= dk.height) continue;
      const uint16_t mm = c.depth.at(x, y);
      seen[i] = mm != 0 && std::abs(mm * 0.001 - p.z()) < 0.005;
    }
  }
  const ScanResult r = scanner.Finish();
  EXPECT_TRUE(r.complete) << r.reason;
  const Eigen::AlignedBox3f box = truth_mesh.Bounds();
  // The scan's object frame against the part's: from the first frame's truth.
  const Pose part_from_object = truth.part_from_depth[0] * r.frames[0].object_from_depth.Inverse();
  double worst = 0;
  for (size_t k = 0; k < r.frames.size(); ++k) {
    worst = std::max(worst, CornerError(part_from_object * r.frames[k].object_from_depth, truth.part_from_depth[k], box));
  }
  // Loop: the last capture is the first again, so the sensor's pose relative to the part must be
  // the first's.
  const Pose first = r.frames.front().object_from_depth, last = r.frames.back().object_from_depth;
  const double loop = CornerError(first, last, box);  // object frame, the part's box roughly
  // The mesh against the true mesh, both ways.
  Mesh recon = r.mesh;
  for (auto& p : recon.primitives[0].positions) p = (part_from_object * p.cast<double>()).cast<float>();
  std::vector<Eigen::Vector3f> rs, rn, seen_ts;
  SampleSurface(recon, 0.001, &rs, &rn);
  for (size_t i = 0; i < ts.size(); ++i) {
    if (seen[i]) seen_ts.push_back(ts[i]);
  }
  const std::vector<double> to_truth = DistancesToMesh(rs, truth_mesh), to_recon = DistancesToMesh(seen_ts, recon);
  const std::vector<double> all_to_recon = DistancesToMesh(ts, recon);
  std::printf("[ figures  ] %zu frames, %d keyframes, %d loop edges, %d fallbacks; loop residual %.2f -> %.2f mm; "
              "loop error %.2f mm; worst frame %.2f mm\n",
              r.frames.size(), r.keyframes, r.loop_edges, r.fallbacks, 1000 * r.loop_residual_before_m,
              1000 * r.loop_residual_after_m, 1000 * loop, 1000 * worst);
  std::printf("[ figures  ] mesh %zu vertices; recon->truth mean %.2f p95 %.2f mm; seen truth (%.0f %%)->recon mean %.2f "
              "p95 %.2f mm (all of it: %.2f, %.2f); watertight %d\n",
              recon.VertexCount(), 1000 * Mean(to_truth), 1000 * Percentile(to_truth, 0.95),
              100.0 * seen_ts.size() / ts.size(), 1000 * Mean(to_recon), 1000 * Percentile(to_recon, 0.95),
              1000 * Mean(all_to_recon), 1000 * Percentile(all_to_recon, 0.95), r.watertight);
  std::printf("[ figures  ] register %.2f s, graph %.2f s, integrate %.1f ms/frame, surface %.2f s, mesh %.2f s, colour %.2f s\n",
              r.register_s, r.graph_s, 1000 * r.integrate_s / r.frames.size(), r.surface_s, r.mesh_s, r.color_s);
  EXPECT_LE(loop, 0.001);
  EXPECT_LE(worst, 0.003);
  EXPECT_LE(Mean(to_truth), 0.001);
  EXPECT_LE(Percentile(to_truth, 0.95), 0.003);
  EXPECT_LE(Mean(to_recon), 0.001);
  EXPECT_LE(Percentile(to_recon, 0.95), 0.003);
  EXPECT_GT(seen_ts.size(), ts.size() * 0.6);
  EXPECT_TRUE(r.watertight);
  // Colours: the part is orange-brown (albedo 0.7, 0.45, 0.2): seen vertices are redder than blue.
  const auto& colors = r.mesh.primitives[0].colors;
  ASSERT_EQ(colors.size(), r.mesh.primitives[0].positions.size());
  size_t warm = 0;
  for (const auto& c : colors) warm += c.x() > c.z() + 0.05f;
  EXPECT_GT(warm, colors.size() / 2);
  EXPECT_EQ(OpenEdges(r.mesh.primitives[0]), 0u);
  SaveGlb(test::OutputDir() + "/scan_turntable.glb", r.mesh);
}

}  // namespace
}  // namespace sar::recon
