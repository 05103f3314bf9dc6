#include "sar/session/rig_check.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <set>

#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/rig/projector_view.h"
#include "sar/scene/scene_renderer.h"
#include "sar/session/runtime.h"
#include "sar/session/scripted_operator.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::session {
namespace {

// The line through the pixels of one colour (robust to the arrow heads and the axis's label).
cv::Vec4f FitColourLine(const Image& img, bool red) {
  std::vector<cv::Point2f> px;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const uint8_t* d = img.at(x, y);
      const int r = d[0], g = d[1], b = d[2];
      const bool hit = red ? r > 180 && g < 110 && b < 110 : g > 180 && r < 110 && b < 110;
      if (hit) px.emplace_back(static_cast<float>(x), static_cast<float>(y));
    }
  EXPECT_GT(px.size(), 100u) << (red ? "red" : "green") << " axis";
  cv::Vec4f line;
  // Fit, keep the pixels within 3 px of the line (the shaft, not the label beside it), fit again.
  for (int pass = 0; pass < 4 && px.size() >= 2; ++pass) {
    cv::fitLine(px, line, cv::DIST_HUBER, 0, 0.01, 0.01);
    std::vector<cv::Point2f> near;
    for (const cv::Point2f& q : px) {
      if (std::abs((q.x - line[2]) * line[1] - (q.y - line[3]) * line[0]) < 3) near.push_back(q);
    }
    px.swap(near);
  }
  return line;
}

// Where the true projector's ray through `pixel` meets the twin's bench (z = 0).
Eigen::Vector3d OnTrueBench(const rig::ProjectorDevice& truth, const Eigen::Vector2d& pixel) {
  const std::optional<Eigen::Vector3d> ray = truth.intrinsics.Unproject(pixel);
  EXPECT_TRUE(ray.has_value());
  const Eigen::Vector3d eye = truth.workbench_from_device.translation();
  const Eigen::Vector3d d = truth.workbench_from_device.RotationMatrix() * *ray;
  return eye + d * (-eye.z() / d.z());
}

// The check's purpose: the origin and the axes it projects land where the bench's frame is. The
// truth is the twin's projector (sim::TwinTruth), which the runtime never reads; the picture
// goes through the rig's calibration and the renderer.
TEST(RigCheck, TheProjectedOriginAndAxesLandOnTheTwinsBenchFrame) {
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
  lesson::BenchCheckComposer composer(projector, &depth);
  const std::vector<lesson::CheckButton> buttons = lesson::BenchCheckButtonRows(projector, depth);
  const Image img = renderer.Render(composer.Compose(buttons, ""), projector);
  const std::string out = test::OutputDir() + "/rig_check";
  std::filesystem::create_directories(out);
  SavePng(out + "/projector.png", img);

  const cv::Vec4f xl = FitColourLine(img, true), yl = FitColourLine(img, false);
  // The crossing of the two lines: p + s u = q + t v.
  const Eigen::Vector2d p(xl[2], xl[3]), u(xl[0], xl[1]), q(yl[2], yl[3]), v(yl[0], yl[1]);
  Eigen::Matrix2d a;
  a << u, -v;
  const Eigen::Vector2d st = a.colPivHouseholderQr().solve(q - p);
  const Eigen::Vector2d origin_px = p + st.x() * u;
  const rig::ProjectorDevice truth = sim::TwinTruth(rig).projector;
  const Eigen::Vector3d origin = OnTrueBench(truth, origin_px);
  // The x axis's direction on the bench, from two of its pixels 100 px apart.
  const Eigen::Vector2d along = u.x() * (OnTrueBench(truth, origin_px + 100 * u) - origin).x() >= 0 ? u : -u;
  const Eigen::Vector3d x_dir = (OnTrueBench(truth, origin_px + 100 * along) - origin).normalized();
  const double x_deg = std::abs(std::atan2(x_dir.y(), x_dir.x())) * 180 / M_PI;
  const Eigen::Vector3d y_dir = (OnTrueBench(truth, origin_px - 100 * v) - origin).normalized();
  const double yx_deg = std::acos(std::clamp(x_dir.dot(y_dir), -1.0, 1.0)) * 180 / M_PI;
  std::printf(
      "projected origin lands %.2f mm from the twin's (%.2f, %.2f mm); x axis %.3f deg off +x; "
      "axes %.3f deg apart\n",
      1000 * origin.head<2>().norm(),
      1000 * origin.x(),
      1000 * origin.y(),
      x_deg,
      yx_deg);
  // The same through the believed origin's pixel: what the calibration alone puts there.
  const Eigen::Vector2d believed_px =
      projector.intrinsics.Project(projector.camera_from_workbench * Eigen::Vector3d::Zero());
  std::printf("the lines cross %.2f px from the believed origin's pixel, which lands %.2f mm from the twin's\n",
              (origin_px - believed_px).norm(),
              1000 * OnTrueBench(truth, believed_px).head<2>().norm());
  EXPECT_LT(origin.head<2>().norm(), 0.0006);
  EXPECT_LT(x_deg, 0.2);
  EXPECT_NEAR(std::abs(yx_deg - 90), 0, 0.4) << "the y axis is not square to the x axis on the bench";

  // The picture for docs/calibration.md: the board laid with its origin corner on the bench's
  // origin (the first pose moved there), under the check without its buttons, as the bench
  // camera sees it.
  rig::Rig board_rig = rig::WithOnlyTheBoard(rig);
  board_rig.scene.has_chessboard = true;
  board_rig.scene.chessboard.workbench_from_board =
      Pose(Eigen::Quaterniond::Identity(), {0, 0, rig::Chessboard::kThicknessM});
  auto camera = devices::OpenBenchCamera(board_rig, *platform, {});
  ASSERT_TRUE(camera);
  const Image shot = camera->Capture(renderer.Render(composer.Compose({}, ""), projector), 0, 0);
  SavePng(out + "/board_at_origin_full.png", shot);
  // Cropped to the board and the axes, where the camera (as calibrated) sees them.
  Eigen::AlignedBox2d crop;
  const Pose camera_from_workbench = rig.camera.workbench_from_device.Inverse();
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(-0.09, -0.06, 0),
                                   Eigen::Vector3d(0.33, -0.06, 0),
                                   Eigen::Vector3d(0.33, 0.22, 0),
                                   Eigen::Vector3d(-0.09, 0.22, 0)}) {
    crop.extend(rig.camera.intrinsics.Project(camera_from_workbench * c));
  }
  crop =
      crop.intersection(Eigen::AlignedBox2d(Eigen::Vector2d::Zero(), Eigen::Vector2d(shot.width - 1, shot.height - 1)));
  ASSERT_FALSE(crop.isEmpty());
  Image cropped(static_cast<int>(crop.sizes().x()), static_cast<int>(crop.sizes().y()));
  for (int y = 0; y < cropped.height; ++y)
    for (int x = 0; x < cropped.width; ++x) {
      const uint8_t* from = shot.at(x + static_cast<int>(crop.min().x()), y + static_cast<int>(crop.min().y()));
      std::copy(from, from + 4, cropped.at(x, y));
    }
  SavePng(out + "/board_at_origin.png", cropped);
}

// Every test button is placed where both devices reach, clear of the axes, and a scripted
// operator pressing each once is read as exactly one press each, near its centre, with the
// state changes in touch.csv.
TEST(RigCheck, EveryButtonPressedOnceIsReadOnceOnTheTwin) {
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
  RigCheckOptions o;
  o.buttons = lesson::BenchCheckButtonRows(projector, depth);
  ASSERT_EQ(o.buttons.size(), 10u);
  std::vector<std::pair<std::string, Eigen::Vector2d>> presses;
  for (const lesson::CheckButton& b : o.buttons) {
    const Eigen::Vector3d c = b.workbench_from_button.translation();
    EXPECT_FALSE(std::abs(c.x()) < 0.04 && c.y() > -0.03 && c.y() < 0.18) << b.name << " lies on the y axis";
    EXPECT_FALSE(std::abs(c.y()) < 0.04 && c.x() > -0.03 && c.x() < 0.18) << b.name << " lies on the x axis";
    presses.emplace_back(b.name, c.head<2>());
  }
  o.operator_script = PlanPresses(presses, RigTouchOptions(rig)).script;
  o.out_dir = test::OutputDir() + "/rig_check/run";
  o.progress = false;
  const RigCheckReport r = RunRigCheck(rig, o);
  std::printf("%s", r.Summary().c_str());
  EXPECT_EQ(r.stopped_by, "the end of the operator's script");
  ASSERT_EQ(r.buttons.size(), o.buttons.size());
  for (size_t i = 0; i < r.buttons.size(); ++i) {
    EXPECT_EQ(r.buttons[i].presses, 1) << r.buttons[i].name;
    for (const Eigen::Vector3d& c : r.buttons[i].press_centroids) {
      const Eigen::Vector3d off = o.buttons[i].workbench_from_button.Inverse() * c;
      EXPECT_LT(off.head<2>().norm(), 0.02) << r.buttons[i].name << ": the touch's centre is far from the button";
    }
  }
  EXPECT_TRUE(std::filesystem::exists(o.out_dir + "/projector.png"));
  EXPECT_TRUE(std::filesystem::exists(o.out_dir + "/camera.png"));
  std::ifstream csv(o.out_dir + "/touch.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "t_s,button,state,points,guard_points,covered,tip_outside_mm,pad_x_mm,pad_y_mm,progress");
  std::set<std::string> seen;
  while (std::getline(csv, line)) {
    const size_t a = line.find(','), b = line.find(',', a + 1);
    seen.insert(line.substr(a + 1, b - a - 1));
  }
  EXPECT_EQ(seen.size(), o.buttons.size()) << "every button has its touch log";
}

}  // namespace
}  // namespace sar::session
