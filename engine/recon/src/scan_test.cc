// A hand-held scan of the demo housing on the simulated rig (Kinect noise), fused into a TSDF
// with the sensor poses known, against the true mesh.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "free_space.h"
#include "sar/assets/mesh.h"
#include "sar/camera/gl_projection.h"
#include "sar/core/stats.h"
#include "sar/gfx/platform.h"
#include "sar/recon/fusion.h"
#include "sar/recon/outline.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::recon {
namespace {

TEST(Scan, AFusedHandHeldScanOfTheHousingLiesOnTheTrueSurface) {
  const std::string mesh_path = test::SourceDir() + "/content/demo/gearbox_housing.glb";
  rig::Rig rig = rig::LoadRig("sim");
  rig.scene.hand.clear();
  rig.scene.parts.clear();
  rig::SimPart part;
  part.name = "part";
  part.mesh = mesh_path;
  part.albedo = {0.6, 0.6, 0.62};
  const Pose workbench_from_part(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())), {0.02, 0.2, 0});
  part.workbench_from_object = workbench_from_part;
  rig.scene.parts.push_back(part);
  auto platform = gfx::CreatePlatform();
  sim::Simulator sim(rig, *platform);
  TsdfFusion fusion(rig.depth.intrinsics, FusionOptions());
  // 36 views on a circle 0.45 m out and 0.45 m up from the part, looking at its centre.
  const Eigen::Vector3d centre = workbench_from_part * Eigen::Vector3d(0, 0, 0.03);
  for (int i = 0; i < 36; ++i) {
    const double a = 2 * M_PI * i / 36;
    const Eigen::Vector3d eye = centre + Eigen::Vector3d(0.45 * std::cos(a), 0.45 * std::sin(a), 0.45);
    const Pose workbench_from_depth = LookAt(eye, centre, {0, 0, 1});
    sim.SetDepthSensorPose(workbench_from_depth);
    const DepthFrame f = sim.RenderDepth(0.0, static_cast<uint64_t>(i));
    const int kept = fusion.Integrate(f, workbench_from_part.Inverse() * workbench_from_depth);
    ASSERT_GT(kept, 1000) << "view " << i;
  }
  const SurfacePoints s = fusion.Surface();
  ASSERT_GT(s.points.size(), 10000u);
  const Mesh truth = LoadMesh(mesh_path);
  const std::vector<double> d = DistancesToMesh(s.points, truth);
  double mean = 0;
  for (double x : d) mean += x;
  mean /= static_cast<double>(d.size());
  std::printf(
      "[ figures  ] %zu surface points from %d frames: distance to the true mesh mean %.2f mm, p95 %.2f mm; "
      "integration %.1f ms per frame\n",
      s.points.size(),
      fusion.frames(),
      1000 * mean,
      1000 * Percentile(d, 0.95),
      1000 * fusion.integrate_seconds() / fusion.frames());
  // With the poses known the fusion alone must do much better than issue #8's mean <= 1 mm and
  // p95 <= 3 mm for the whole scan (scanner_test): measured 0.23 and 0.70 mm.
  EXPECT_LE(mean, 0.0005);
  EXPECT_LE(Percentile(d, 0.95), 0.0015);
  // The bench is cut away: nothing below the part's base.
  for (const auto& p : s.points) ASSERT_GT(p.z(), -0.002f);
}

// The free-space rule's two readings (free_space.h): one view 0.5 m above a bench, with a band
// of pixels without readings (a projector's shadow) beside a part's edge.
TEST(Scan, SpaceTheFieldDidNotReachTakesTheLooserReading) {
  PinholeCamera k;
  k.width = 64, k.height = 48, k.fx = k.fy = 60, k.cx = 32, k.cy = 24;
  std::vector<uint16_t> depth(static_cast<size_t>(k.width) * k.height, 500);  // the bench, 0.5 m
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < 20; ++x) depth[static_cast<size_t>(y) * k.width + x] = 450;  // the part's top
    for (int x = 20; x < 22; ++x) depth[static_cast<size_t>(y) * k.width + x] = 0;   // the shadow
  }
  depth[static_cast<size_t>(10) * k.width + 40] = 0;  // one pixel without a reading, out on the bench
  const std::vector<DepthView> views = {{Pose(), &depth}};
  const FreeSpace space(k, views, 0.003, 1);
  const auto at = [&](double u, double v, double z) {  // the point at pixel (u, v), z along the axis
    return Eigen::Vector3f(
        static_cast<float>((u - k.cx) / k.fx * z), static_cast<float>((v - k.cy) / k.fy * z), static_cast<float>(z));
  };
  using S = FreeSpace::Space;
  // Beside the shadow, on the bench's side: one of the 3 x 3 has no reading.
  EXPECT_FALSE(space.Empty(at(22, 24, 0.47), S::kSeen));
  EXPECT_TRUE(space.Empty(at(22, 24, 0.47), S::kUnseen));
  // In the shadow: the pixel itself has no reading, nor do 6 of its 9.
  EXPECT_FALSE(space.Empty(at(21, 24, 0.47), S::kUnseen));
  EXPECT_FALSE(space.Empty(at(20, 24, 0.47), S::kUnseen));
  // Beside the part's top: its reading is the nearest, and the point lies behind it.
  EXPECT_FALSE(space.Empty(at(19, 24, 0.47), S::kUnseen));
  EXPECT_TRUE(space.Empty(at(10, 24, 0.44), S::kSeen));
  // Out on the bench: a point 3 mm or less in front of the reading is not seen past.
  EXPECT_TRUE(space.Empty(at(50, 30, 0.49), S::kSeen));
  EXPECT_FALSE(space.Empty(at(50, 30, 0.498), S::kSeen));
  // Next to the one pixel without a reading: only the looser reading sees past it.
  EXPECT_FALSE(space.Empty(at(41, 10, 0.49), S::kSeen));
  EXPECT_TRUE(space.Empty(at(41, 10, 0.49), S::kUnseen));
  EXPECT_FALSE(space.Empty(at(40, 10, 0.49), S::kUnseen));
}

}  // namespace
}  // namespace sar::recon
