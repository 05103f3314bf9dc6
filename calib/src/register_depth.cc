#include "sar/calib/register_depth.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "sar/core/error.h"

namespace sar::calib {

DepthRegistration RegisterDepthSensor(const Image& ir, const DepthFrame& depth, const BoardSpec& board) {
  board.Check();
  const PinholeCamera& k = depth.intrinsics;
  std::vector<Eigen::Vector2d> found;
  if (!FindBoardCorners(ir, board, &found)) {
    throw InputError({"", 0, 0, "depth"},
                     "depth registration: the board is not found in the sensor's IR image (cover the IR "
                     "projector or use an IR flood light; the whole board must be in view)");
  }
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  for (int r = 0; r < board.inner_rows; ++r)
    for (int c = 0; c < board.inner_cols; ++c)
      obj.emplace_back(static_cast<float>(c * board.square_m), static_cast<float>(r * board.square_m), 0.0f);
  for (const auto& p : found) img.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  const cv::Matx33d kk(k.fx, k.skew, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const cv::Vec<double, 5> dd(k.distortion.k1, k.distortion.k2, k.distortion.p1, k.distortion.p2, k.distortion.k3);
  cv::Mat rvec, tvec, rm;
  cv::solvePnP(obj, img, kk, dd, rvec, tvec);
  cv::Rodrigues(rvec, rm);
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = rm.at<double>(i, j);
  // The same workbench frame as CalibrateProjectorCamera: z up, the grid at x, y >= 0.
  const Pose sensor_from_workbench_pnp =
      Pose(r, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2))) *
      Pose(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), Eigen::Vector3d::Zero()) *
      Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, -(board.inner_rows - 1) * board.square_m, 0));

  // The board's plane in the depth: readings inside the inner-corner grid (shrunk by half a
  // square, away from the edges where depth sensors fail), least squares.
  const Pose workbench_from_sensor_pnp = sensor_from_workbench_pnp.Inverse();
  const double s = board.square_m, w = (board.inner_cols - 1) * s, h = (board.inner_rows - 1) * s;
  const PointCloud cloud = ToPointCloud(depth);
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : cloud.points) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3d q = workbench_from_sensor_pnp * p.cast<double>();
    if (q.x() > 0.5 * s && q.x() < w - 0.5 * s && q.y() > 0.5 * s && q.y() < h - 0.5 * s && std::abs(q.z()) < 0.02) {
      pts.push_back(p.cast<double>());
    }
  }
  if (pts.size() < 200) {
    throw InputError({"", 0, 0, "depth"},
                     "depth registration: only " + std::to_string(pts.size()) +
                         " depth readings on the board (is it within the sensor's range, not too oblique?)");
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);  // smallest eigenvalue: the normal (sensor frame)
  const Eigen::Vector3d up_pnp = sensor_from_workbench_pnp.RotationMatrix().col(2);
  if (n.dot(up_pnp) < 0) n = -n;
  double sum2 = 0;
  for (const auto& p : pts) sum2 += std::pow((p - mean).dot(n), 2);
  DepthRegistration out;
  out.workbench_from_sensor = workbench_from_sensor_pnp;
  out.plane_points = static_cast<int>(pts.size());
  out.plane_rms_mm = std::sqrt(sum2 / static_cast<double>(pts.size())) * 1000;
  out.plane_angle_deg = std::acos(std::clamp(n.dot(up_pnp), -1.0, 1.0)) * 180 / M_PI;
  out.plane_offset_mm = (workbench_from_sensor_pnp * mean).z() * 1000;
  return out;
}

}  // namespace sar::calib
