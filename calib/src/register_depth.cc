#include "sar/calib/register_depth.h"

#include <Eigen/Cholesky>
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

namespace {

struct BenchPixel {
  double u, v;      // pixel
  double measured;  // mean 1/z read, 1/m
  double expected;  // 1/z where the pose puts the bench, 1/m
  bool used = false;
};

// Least squares for the grid's offsets: the data (bilinear weights) plus the second differences
// along rows and columns, weighted by `smoothness` times the data's pixels per node.
std::vector<double> SolveGrid(const std::vector<BenchPixel>& px, const DepthCorrection& shape, double smoothness) {
  const int n = shape.cols * shape.rows;
  Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd atb = Eigen::VectorXd::Zero(n);
  int used = 0;
  for (const BenchPixel& p : px) {
    if (!p.used) continue;
    ++used;
    int idx[4];
    double w[4];
    shape.Bilinear(p.u, p.v, idx, w);
    const double r = p.measured - p.expected;
    for (int a = 0; a < 4; ++a) {
      atb(idx[a]) += w[a] * r;
      for (int b = 0; b < 4; ++b) ata(idx[a], idx[b]) += w[a] * w[b];
    }
  }
  const double lambda = smoothness * std::max(1.0, static_cast<double>(used) / n);
  const auto second_difference = [&](int i0, int i1, int i2) {
    const int idx[3] = {i0, i1, i2};
    const double c[3] = {1, -2, 1};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) ata(idx[a], idx[b]) += lambda * c[a] * c[b];
  };
  for (int y = 0; y < shape.rows; ++y)
    for (int x = 1; x + 1 < shape.cols; ++x)
      second_difference(y * shape.cols + x - 1, y * shape.cols + x, y * shape.cols + x + 1);
  for (int y = 1; y + 1 < shape.rows; ++y)
    for (int x = 0; x < shape.cols; ++x)
      second_difference((y - 1) * shape.cols + x, y * shape.cols + x, (y + 1) * shape.cols + x);
  const Eigen::VectorXd sol = ata.ldlt().solve(atb);
  return {sol.data(), sol.data() + n};
}

double DepthMm(double inverse_depth) { return inverse_depth > 0 ? 1000 / inverse_depth : 0; }

}  // namespace

DepthCorrectionFit FitDepthCorrection(const std::vector<DepthFrame>& frames,
                                      const Pose& bench_from_sensor,
                                      const DepthCorrectionOptions& o) {
  if (frames.empty()) throw InputError({"", 0, 0, "depth"}, "depth correction: no depth frames");
  const DepthFrame& f0 = frames[0];
  const PinholeCamera& k = f0.intrinsics;
  const Eigen::Matrix3d r = bench_from_sensor.RotationMatrix();
  const Eigen::Vector3d& t = bench_from_sensor.translation();
  for (const DepthFrame& f : frames) {
    if (f.width != f0.width || f.height != f0.height)
      throw InputError({"", 0, 0, "depth"}, "depth correction: the frames differ in size");
  }
  std::vector<BenchPixel> px;
  int sampled = 0;
  for (int y = 0; y < f0.height; y += o.step_px) {
    for (int x = 0; x < f0.width; x += o.step_px) {
      ++sampled;
      double sum = 0;
      int count = 0;
      for (const DepthFrame& f : frames) {
        if (const uint16_t d = f.at(x, y)) sum += 1000.0 / d, ++count;
      }
      if (2 * count < static_cast<int>(frames.size())) continue;  // mostly no reading here
      const std::optional<Eigen::Vector3d> ray = k.Unproject(Eigen::Vector2d(x, y));
      if (!ray) continue;
      const double down = (r * *ray).z();
      if (down > -1e-6) continue;      // the ray never reaches the bench
      const double z = -t.z() / down;  // along the optical axis (the ray has z = 1)
      if (z <= 0) continue;
      BenchPixel p{static_cast<double>(x), static_cast<double>(y), sum / count, 1 / z};
      p.used = std::abs(DepthMm(p.measured) - 1000 * z) < 1000 * o.gate_m;
      px.push_back(p);
    }
  }
  DepthCorrectionFit fit;
  DepthCorrection& c = fit.correction;
  c.width = f0.width, c.height = f0.height, c.cols = o.cols, c.rows = o.rows;
  const auto count_used = [&] {
    return static_cast<int>(std::count_if(px.begin(), px.end(), [](const BenchPixel& p) { return p.used; }));
  };
  // At least a third of the image on the bench, so the grid rests on data over most of it.
  const auto check = [&] {
    if (3 * count_used() < sampled) {
      throw InputError({"", 0, 0, "depth"},
                       "depth correction: only " + std::to_string(count_used()) + " of " + std::to_string(sampled) +
                           " sampled pixels read the bench where the sensor's pose puts it (clear the bench; is the "
                           "sensor registered?)");
    }
  };
  check();
  c.inverse_depth_offset_per_m = SolveGrid(px, c, o.smoothness);
  // Second pass: what lies more than 4 sigma (robust, from the median absolute deviation) from the
  // first fit is not the bench.
  std::vector<double> dev;
  for (const BenchPixel& p : px)
    if (p.used) dev.push_back(std::abs(p.measured - p.expected - c.Offset(p.u, p.v)));
  std::nth_element(dev.begin(), dev.begin() + static_cast<std::ptrdiff_t>(dev.size() / 2), dev.end());
  const double sigma = 1.4826 * dev[dev.size() / 2];
  for (BenchPixel& p : px) p.used = p.used && std::abs(p.measured - p.expected - c.Offset(p.u, p.v)) < 4 * sigma;
  check();
  c.inverse_depth_offset_per_m = SolveGrid(px, c, o.smoothness);

  double before2 = 0, after2 = 0;
  for (const BenchPixel& p : px) {
    if (!p.used) continue;
    const double truth = DepthMm(p.expected);
    const double before = DepthMm(p.measured) - truth, after = DepthMm(p.measured - c.Offset(p.u, p.v)) - truth;
    before2 += before * before, after2 += after * after;
    fit.after_max_mm = std::max(fit.after_max_mm, std::abs(after));
  }
  fit.pixels = count_used();
  fit.image_fraction = static_cast<double>(fit.pixels) / sampled;
  fit.before_rms_mm = std::sqrt(before2 / fit.pixels);
  fit.after_rms_mm = std::sqrt(after2 / fit.pixels);
  if (const std::string problem = c.Problem(); !problem.empty())
    throw InputError({"", 0, 0, "depth"}, "depth correction: the fit is not usable: " + problem);
  return fit;
}

}  // namespace sar::calib
