#include "sar/calib/validate.h"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/scene/scene_renderer.h"

namespace sar::calib {
namespace {

cv::Matx33d K(const PinholeCamera& k) { return {k.fx, k.skew, k.cx, 0, k.fy, k.cy, 0, 0, 1}; }
cv::Vec<double, 5> D(const PinholeCamera& k) {
  return {k.distortion.k1, k.distortion.k2, k.distortion.p1, k.distortion.p2, k.distortion.k3};
}

// The point of the board plane (board frame, z = 0) seen at camera pixel `px`.
Eigen::Vector2d OnBoard(const PinholeCamera& k, const Pose& camera_from_board, const Eigen::Vector2d& px) {
  const auto ray = k.Unproject(px);
  SAR_CHECK(ray.has_value());
  const Pose board_from_camera = camera_from_board.Inverse();
  const Eigen::Vector3d& o = board_from_camera.translation();
  const Eigen::Vector3d d = board_from_camera.RotationMatrix() * *ray;
  const Eigen::Vector3d p = o + d * (-o.z() / d.z());
  return p.head<2>();
}

}  // namespace

ValidationReport ValidateCalibration(const DeviceCalibration& camera,
                                     const DeviceCalibration& projector,
                                     const BoardSpec& board,
                                     gfx::Platform& platform,
                                     const std::function<Image(const Image&)>& capture) {
  board.Check();
  const PinholeCamera& ck = camera.intrinsics;
  const PinholeCamera& pk = projector.intrinsics;
  // 1. The board, seen by the camera with the projector dark.
  const Image dark_projector(pk.width, pk.height);
  Image unlit = capture(dark_projector);
  Image lit_white = capture([&] {
    Image w(pk.width, pk.height);
    std::fill(w.rgba.begin(), w.rgba.end(), 255);
    return w;
  }());
  std::vector<Eigen::Vector2d> found;
  if (!FindBoardCorners(lit_white, board, &found)) {
    throw InputError({"", 0, 0, "camera"},
                     "validation: chessboard not found in the camera image; put the whole board in view, lit");
  }
  std::vector<cv::Point2f> corners;
  for (const auto& p : found) corners.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  std::vector<cv::Point3f> obj;
  for (int r = 0; r < board.inner_rows; ++r)
    for (int c = 0; c < board.inner_cols; ++c)
      obj.emplace_back(static_cast<float>(c * board.square_m), static_cast<float>(r * board.square_m), 0.0f);
  cv::Mat rvec, tvec, rm;
  cv::solvePnP(obj, corners, K(ck), D(ck), rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
  cv::Rodrigues(rvec, rm);
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = rm.at<double>(i, j);
  const Pose camera_from_board(r, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  // 2. The projector's pose relative to the board, through the calibration.
  const Pose projector_from_camera = projector.workbench_from_device.Inverse() * camera.workbench_from_device;
  const Pose projector_from_board = projector_from_camera * camera_from_board;
  // 3. Small squares (a quarter of a square's side) on the printed inner corners, rendered from
  //    the projector with the OpenGL projector model, lens distortion included.
  const float side = static_cast<float>(board.square_m / 4);
  std::vector<MeshPrimitive> squares;
  for (const cv::Point3f& p : obj) {
    squares.push_back(Transformed(MakeQuad(side, side), Eigen::Affine3f(Eigen::Translation3f(p.x, p.y, 0))));
  }
  Scene scene;
  SceneObject o;
  o.mesh = std::make_shared<const Mesh>(MakeMesh(std::move(squares)));
  scene.objects.push_back(o);
  ValidationReport report;
  {
    SceneRenderer renderer(platform);
    report.projected = renderer.Render(scene, {pk, projector_from_board, {}});  // the board frame as the world
  }
  // 4. Where the squares landed: centroids of (lit - unlit) around each corner in the camera.
  const Image lit = capture(report.projected);
  const double window = 0.35 * board.square_m;  // metres on the board, around each corner
  report.board_distance_m =
      (camera_from_board *
       Eigen::Vector3d((board.inner_cols - 1) * board.square_m / 2, (board.inner_rows - 1) * board.square_m / 2, 0))
          .norm();
  std::vector<double> errors;
  for (size_t i = 0; i < obj.size(); ++i) {
    const Eigen::Vector2d corner(corners[i].x, corners[i].y);
    const Eigen::Vector2d printed = OnBoard(ck, camera_from_board, corner);
    // Window radius in pixels: how large `window` looks at this corner.
    const double px_per_m = ck.fx / (camera_from_board * Eigen::Vector3d(obj[i].x, obj[i].y, 0)).z();
    const int rad = std::max(3, static_cast<int>(window * px_per_m));
    double sw = 0, su = 0, sv = 0;
    for (int y = static_cast<int>(corner.y()) - rad; y <= static_cast<int>(corner.y()) + rad; ++y) {
      for (int x = static_cast<int>(corner.x()) - rad; x <= static_cast<int>(corner.x()) + rad; ++x) {
        if (x < 0 || y < 0 || x >= lit.width || y >= lit.height) continue;
        const double w = std::max(0, lit.at(x, y)[0] - unlit.at(x, y)[0] - 8);  // above the noise
        sw += w, su += w * x, sv += w * y;
      }
    }
    if (sw <= 0) {
      throw InputError({"", 0, 0, "projector"},
                       "validation: the projected square at corner " + std::to_string(i) +
                           " was not seen; is the projector on and the board lit?");
    }
    const Eigen::Vector2d landed = OnBoard(ck, camera_from_board, {su / sw, sv / sw});
    report.offsets_mm.push_back((landed - printed) * 1000);
    errors.push_back(report.offsets_mm.back().norm());
  }
  double sum2 = 0;
  for (double e : errors) sum2 += e * e, report.max_mm = std::max(report.max_mm, e);
  report.rms_mm = std::sqrt(sum2 / errors.size());
  // 5. Heat map: the camera image with a disc per corner, green (0 mm) to red (2 mm or more).
  report.heat_map = lit_white;
  for (size_t i = 0; i < errors.size(); ++i) {
    const double t = std::min(1.0, errors[i] / 2.0);
    const uint8_t col[3] = {static_cast<uint8_t>(255 * t), static_cast<uint8_t>(255 * (1 - t)), 0};
    for (int dy = -7; dy <= 7; ++dy)
      for (int dx = -7; dx <= 7; ++dx) {
        const int x = static_cast<int>(corners[i].x) + dx, y = static_cast<int>(corners[i].y) + dy;
        if (dx * dx + dy * dy > 49 || x < 0 || y < 0 || x >= lit.width || y >= lit.height) continue;
        uint8_t* p = report.heat_map.at(x, y);
        p[0] = col[0], p[1] = col[1], p[2] = col[2];
      }
  }
  return report;
}

}  // namespace sar::calib
