// The outline check against the twin's truth: the same centre-line pixels read against the part's
// true edges (its outline drawn from the true camera at its true pose, not Canny), with the
// runtime's calibration and a believed pose that is right or off by a few millimetres or degrees.
#include "sar/session/outline_check.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::session {
namespace {

// The truth for one reading: each of its centre-line pixels' distance to the part's true edges
// (in the true camera), over those within the search distance: the median in mm.
struct Truth {
  double median_mm = 0;
  double matched = 0;
};

constexpr int kUp = 4;  // the truth is drawn at 4x the camera's resolution

Truth TrueDistances(const OutlineReading& r, const Image& true_edges, double mm_per_px, double search_mm) {
  cv::Mat rgba(true_edges.height, true_edges.width, CV_8UC4, const_cast<uint8_t*>(true_edges.rgba.data())), g;
  cv::extractChannel(rgba, g, 1);
  cv::Mat distance;
  cv::distanceTransform(g < 64, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  std::vector<double> mm;
  for (const Eigen::Vector2f& p : r.centre_line) {
    const int x = std::clamp(static_cast<int>(std::lround((p.x() + 0.5) * kUp - 0.5)), 0, distance.cols - 1);
    const int y = std::clamp(static_cast<int>(std::lround((p.y() + 0.5) * kUp - 0.5)), 0, distance.rows - 1);
    const double d = distance.at<float>(y, x) / kUp * mm_per_px;
    if (d <= search_mm) mm.push_back(d);
  }
  Truth t;
  if (mm.empty()) return t;
  std::nth_element(mm.begin(), mm.begin() + static_cast<std::ptrdiff_t>(mm.size() / 2), mm.end());
  t.median_mm = mm[mm.size() / 2];
  t.matched = static_cast<double>(mm.size()) / static_cast<double>(r.centre_line.size());
  return t;
}

TEST(OutlineCheck, ReadsTheOverlayErrorAsTheTruthDoes) {
  std::unique_ptr<gfx::Platform> platform = gfx::CreatePlatform();
  rig::Rig belief = devices::LoadCalibratedRig("sim");
  belief.scene.hand.clear();
  sim::Simulator sim(belief, *platform);
  const rig::Rig& truth = sim.rig();
  const rig::SimPart& housing = truth.scene.parts.at(0);
  ASSERT_EQ(housing.name, "housing");
  auto mesh = std::make_shared<const Mesh>(LoadMesh(housing.mesh));
  const Pose true_pose = sim.PartPose("housing");

  OutlineCheck check(belief, *platform);
  uint64_t frame = 0;
  auto capture = [&](const Image& projector_image) {
    return sim.RenderCamera(projector_image, 0, frame++).frame.image;
  };
  // The part's true edges from the true camera: its outline, drawn as the renderer draws outlines.
  SceneRenderer truth_renderer(*platform);
  PinholeCamera fine = truth.camera.intrinsics;  // the true camera at kUp times its resolution
  fine.width *= kUp, fine.height *= kUp;
  fine.fx *= kUp, fine.fy *= kUp;
  fine.cx = (fine.cx + 0.5) * kUp - 0.5, fine.cy = (fine.cy + 0.5) * kUp - 0.5;
  const View true_camera{fine, truth.camera.workbench_from_device.Inverse(), {0.05, 5.0}};
  Scene edges;
  SceneObject o;
  o.mesh = mesh;
  o.workbench_from_object = true_pose;
  o.scale = housing.scale;
  o.style.shading = gfx::Shading::kOutline;
  o.style.color = {0, 1, 0, 1};
  o.style.use_vertex_colors = o.style.use_textures = false;
  edges.objects.push_back(o);
  const Image true_edges = truth_renderer.Render(edges, true_camera);
  SavePng(test::OutputDir() + "/outline_check_true_edges.png", true_edges);

  struct Case {
    const char* what;
    Pose believed;
  };
  auto moved = [&](double dx_mm, double dy_mm, double yaw_deg) {
    return Pose(
        Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ())) * true_pose.rotation(),
        true_pose.translation() + Eigen::Vector3d(dx_mm, dy_mm, 0) / 1000);
  };
  const std::vector<Case> cases = {{"the true pose", true_pose},
                                   {"1 mm off in x", moved(1, 0, 0)},
                                   {"2 mm off in x", moved(2, 0, 0)},
                                   {"2 mm off in y", moved(0, 2, 0)},
                                   {"4 mm off in x and y", moved(2.8, 2.8, 0)},
                                   {"2 degrees off in yaw", moved(0, 0, 2)},
                                   {"4 degrees off in yaw", moved(0, 0, 4)}};
  double first = 0;
  for (const Case& c : cases) {
    const OutlineReading r = check.Measure(capture, mesh, housing.scale, c.believed);
    const Truth t = TrueDistances(r, true_edges, r.mm_per_px, 10.0);
    std::cout << "[ figures  ] outline check, " << c.what << ": " << r.pixels << " centre-line pixels, "
              << r.matched * 100 << " % matched, median " << r.median_mm << " mm, p95 " << r.p95_mm
              << " mm (truth: median " << t.median_mm << " mm, " << t.matched * 100 << " % within 10 mm)"
              << (r.valid ? "" : " - " + r.reason) << "\n";
    ASSERT_TRUE(r.valid) << c.what << ": " << r.reason;
    EXPECT_NEAR(r.median_mm, t.median_mm, 0.35) << c.what;
    if (&c == &cases.front()) first = r.median_mm;
  }
  EXPECT_LT(first, 0.6) << "with the true pose the outline lies on the edges";
  // Far off: the outline lands beside the part, and the check says so instead of a figure.
  const OutlineReading far = check.Measure(capture, mesh, housing.scale, moved(15, 15, 0));
  std::cout << "[ figures  ] outline check, 21 mm off: " << far.pixels << " centre-line pixels, " << far.matched * 100
            << " % matched, median " << far.median_mm << " mm" << (far.valid ? "" : " - " + far.reason) << "\n";
  EXPECT_TRUE(!far.valid || far.median_mm > 2.0);
}

}  // namespace
}  // namespace sar::session
