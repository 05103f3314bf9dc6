// A hand-held scan of the demo housing on the simulated rig (Kinect noise), fused into a TSDF
// with the sensor poses known, against the true mesh.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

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

}  // namespace
}  // namespace sar::recon
