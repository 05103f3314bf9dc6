#include "sar/calib/calibrate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "sar/core/error.h"
#include "sar/core/options.h"
#include "sar/core/paths.h"
#include "sar/core/stats.h"

namespace sar::calib {

const OptionTable<BoardSpec>& BoardSpec::Table() {
  using O = BoardSpec;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("inner_cols", &O::inner_cols, Range::AtLeast(2))
                                          .Add("inner_rows", &O::inner_rows, Range::AtLeast(2))
                                          .Add("square_m", &O::square_m, Range::Above(0));
  return table;
}
bool BoardSpec::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void BoardSpec::Check() const { Table().Check(*this); }

const OptionTable<ProjectorCalibrationOptions>& ProjectorCalibrationOptions::Table() {
  using O = ProjectorCalibrationOptions;
  static const OptionTable<O> table =
      OptionTable<O>()
          .Section("board", &O::board, BoardSpec::Table())
          .Add("homography_half_window_px", &O::homography_half_window_px, Range::AtLeast(3))
          .Add("min_window_points", &O::min_window_points, Range::AtLeast(8))
          .Add("ransac_threshold_px", &O::ransac_threshold_px, Range::Above(0))
          .Add("estimate_k3", &O::estimate_k3)
          .Add("outlier_factor", &O::outlier_factor, Range::Above(1));
  return table;
}
bool ProjectorCalibrationOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void ProjectorCalibrationOptions::Check() const { Table().Check(*this); }

namespace {

cv::Mat Grey(const Image& img) {
  cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<uint8_t*>(img.rgba.data())), grey;
  cv::cvtColor(rgba, grey, cv::COLOR_RGBA2GRAY);
  return grey;
}

PinholeCamera FromCv(const cv::Mat& k, const cv::Mat& d, int w, int h) {
  Eigen::Matrix3d ke;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) ke(i, j) = k.at<double>(i, j);
  const Distortion dd{
      d.at<double>(0), d.at<double>(1), d.at<double>(2), d.at<double>(3), d.total() > 4 ? d.at<double>(4) : 0};
  return PinholeCamera::FromK(w, h, ke, dd);
}

Pose PoseFromRt(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d re;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) re(i, j) = r.at<double>(i, j);
  return {re, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2))};
}

double Rms(const std::vector<cv::Point3f>& obj,
           const std::vector<cv::Point2f>& img,
           const cv::Mat& rvec,
           const cv::Mat& tvec,
           const cv::Mat& k,
           const cv::Mat& d) {
  std::vector<cv::Point2f> proj;
  cv::projectPoints(obj, rvec, tvec, k, d, proj);
  double s = 0;
  for (size_t i = 0; i < img.size(); ++i) s += std::pow(cv::norm(proj[i] - img[i]), 2);
  return std::sqrt(s / std::max<size_t>(1, img.size()));
}

}  // namespace

bool FindBoardCorners(const Image& image, const BoardSpec& board, std::vector<Eigen::Vector2d>* out) {
  const cv::Mat grey = Grey(image);
  std::vector<cv::Point2f> c;
  const cv::Size size(board.inner_cols, board.inner_rows);
  if (!cv::findChessboardCornersSB(grey, size, c, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) {
    // The classic detector finds some boards the sector-based one misses (seen on OpenCV's own
    // sample photographs); its corners are refined to sub-pixel here.
    if (!cv::findChessboardCorners(grey, size, c, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
      return false;
    }
    cv::cornerSubPix(grey,
                     c,
                     cv::Size(11, 11),
                     cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 0.001));
  }
  // OpenCV may start at either end (a half turn): make the first inner square black.
  const int n = board.inner_cols;
  auto square = [&](int i) {  // mean grey of the square right-below corner i, sampled at its centre
    const cv::Point2f m = (c[i] + c[i + 1] + c[i + n] + c[i + n + 1]) * 0.25f;
    return grey.at<uchar>(std::clamp(static_cast<int>(m.y), 0, grey.rows - 1),
                          std::clamp(static_cast<int>(m.x), 0, grey.cols - 1));
  };
  if (square(0) > square(1)) std::reverse(c.begin(), c.end());
  out->clear();
  for (const auto& p : c) out->emplace_back(p.x, p.y);
  return true;
}

namespace {

// The board's inner corners in its own frame (z = 0), row by row.
std::vector<cv::Point3f> BoardPoints(const BoardSpec& board) {
  std::vector<cv::Point3f> points;
  for (int r = 0; r < board.inner_rows; ++r)
    for (int c = 0; c < board.inner_cols; ++c)
      points.emplace_back(static_cast<float>(c * board.square_m), static_cast<float>(r * board.square_m), 0.0f);
  return points;
}

// The corners of one pose seen by both devices: board, camera and projector coordinates.
struct CornerPairs {
  std::vector<cv::Point3f> board;
  std::vector<cv::Point2f> camera, projector;
};

// Projector coordinates of each corner: a homography from camera to projector pixels, fitted to
// the decoded pixels around the corner (locally the board is flat and the lenses linear).
// Corners with too few decoded pixels around them, or no homography, are left out.
CornerPairs ProjectorCorners(const DecodedMaps& decoded,
                             const std::vector<cv::Point2f>& corners,
                             const std::vector<cv::Point3f>& board_points,
                             const ProjectorCalibrationOptions& o) {
  CornerPairs pairs;
  const int cw = decoded.width, ch = decoded.height, r = o.homography_half_window_px;
  for (size_t k = 0; k < corners.size(); ++k) {
    std::vector<cv::Point2f> src, dst;
    const int x0 = static_cast<int>(std::lround(corners[k].x)), y0 = static_cast<int>(std::lround(corners[k].y));
    for (int y = std::max(0, y0 - r); y <= std::min(ch - 1, y0 + r); ++y) {
      for (int x = std::max(0, x0 - r); x <= std::min(cw - 1, x0 + r); ++x) {
        const size_t i = static_cast<size_t>(y) * cw + x;
        if (decoded.column[i] < 0 || decoded.row[i] < 0) continue;
        src.emplace_back(static_cast<float>(x), static_cast<float>(y));
        dst.emplace_back(static_cast<float>(decoded.column[i]), static_cast<float>(decoded.row[i]));
      }
    }
    if (static_cast<int>(src.size()) < o.min_window_points) continue;
    const cv::Mat hm = cv::findHomography(src, dst, cv::RANSAC, o.ransac_threshold_px);
    if (hm.empty()) continue;
    std::vector<cv::Point2f> in{corners[k]}, out;
    cv::perspectiveTransform(in, out, hm);
    pairs.board.push_back(board_points[k]);
    pairs.camera.push_back(corners[k]);
    pairs.projector.push_back(out[0]);
  }
  return pairs;
}

// A pose is an outlier when its worse device's RMS exceeds `factor` times the median (at least
// 0.05 px).
void MarkOutliers(std::vector<ViewReport>* reports, double factor) {
  std::vector<double> errs;
  for (const auto& rep : *reports) errs.push_back(std::max(rep.camera_rms_px, rep.projector_rms_px));
  const double median = Percentile(errs, 0.5);
  for (auto& rep : *reports) {
    rep.outlier = std::max(rep.camera_rms_px, rep.projector_rms_px) > factor * std::max(median, 0.05);
  }
}

// The workbench frame: the board of the first pose, lying on the bench. OpenCV's board frame
// (canonical corners, FindBoardCorners) has z pointing into the board; half a turn about x sets
// z up, and the origin moves to the corner from which every inner corner lies at x >= 0, y >= 0.
// On a board of odd x even inner corners that corner is unique: the square next to it, inside
// the grid, is black.
Pose CameraFromWorkbench(const cv::Mat& rvec, const cv::Mat& tvec, const BoardSpec& board) {
  const double last_row_y = (board.inner_rows - 1) * board.square_m;
  return PoseFromRt(rvec, tvec) *
         Pose(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), Eigen::Vector3d::Zero()) *
         Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, -last_row_y, 0));
}

// Every pose's board corners: in the camera (all of them), and those decoded in the projector,
// with a report per pose. InputError naming the pose when its images are of another size, the
// board is not found, or fewer than half its corners are decoded.
struct Correspondences {
  std::vector<std::vector<cv::Point3f>> obj_cam;
  std::vector<std::vector<cv::Point2f>> cam_pts;
  std::vector<std::vector<cv::Point3f>> obj_both;
  std::vector<std::vector<cv::Point2f>> cam_both, proj_both;
  std::vector<ViewReport> reports;
};

Correspondences Collect(const std::vector<BoardView>& views,
                        const std::vector<cv::Point3f>& board_points,
                        const ProjectorCalibrationOptions& o) {
  const int cw = views[0].white.width, ch = views[0].white.height;
  Correspondences c;
  auto& [obj_cam, cam_pts, obj_both, cam_both, proj_both, reports] = c;
  for (const BoardView& v : views) {
    if (v.white.width != cw || v.white.height != ch || v.decoded.width != cw || v.decoded.height != ch) {
      throw InputError({v.name, 0, 0, ""}, "images of this pose are not the size of the first pose's");
    }
    std::vector<Eigen::Vector2d> found;
    if (!FindBoardCorners(v.white, o.board, &found)) {
      throw InputError({v.name, 0, 0, ""},
                       "chessboard (" + std::to_string(o.board.inner_cols) + "x" + std::to_string(o.board.inner_rows) +
                           " inner corners) not found in the white image: is all of it in view and lit?");
    }
    std::vector<cv::Point2f> corners;
    for (const auto& p : found) corners.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    obj_cam.push_back(board_points);
    cam_pts.push_back(corners);
    // Projector coordinates of each corner: a homography from camera to projector pixels, fitted
    // to the decoded pixels around the corner (locally the board is flat and the lenses linear).
    ViewReport rep;
    rep.name = v.name;
    const CornerPairs both = ProjectorCorners(v.decoded, corners, board_points, o);
    const std::vector<cv::Point3f>& ob = both.board;
    const std::vector<cv::Point2f>&cb = both.camera, &pb = both.projector;
    rep.corners = static_cast<int>(pb.size());
    if (rep.corners < static_cast<int>(board_points.size()) / 2) {
      throw InputError({v.name, 0, 0, ""},
                       "only " + std::to_string(rep.corners) + " of " + std::to_string(board_points.size()) +
                           " corners were decoded in the projector: is the board lit by the projector, "
                           "not in shadow, the exposure right?");
    }
    obj_both.push_back(ob);
    cam_both.push_back(cb);
    proj_both.push_back(pb);
    reports.push_back(rep);
  }

  return c;
}

// How the calibration ended: its projector error and its outlier poses.
void Judge(ProjectorCalibration* out) {
  const int outliers = static_cast<int>(
      std::count_if(out->views.begin(), out->views.end(), [](const ViewReport& v) { return v.outlier; }));
  if (out->projector_rms_px > ProjectorCalibration::kHighRmsPx) {
    out->outcome = CalibrationOutcome::kHighError;
    char buf[160];
    std::snprintf(buf,
                  sizeof buf,
                  "the projector's RMS error is %.2f px (over %.1f): check focus, exposure and that the board is flat",
                  out->projector_rms_px,
                  ProjectorCalibration::kHighRmsPx);
    out->reason = buf;
  } else if (outliers > 0) {
    out->outcome = CalibrationOutcome::kOutlierViews;
    out->reason = std::to_string(outliers) + " of " + std::to_string(out->views.size()) +
                  " poses fit much worse than the rest: recapture or drop them";
  }
}

}  // namespace

CameraCalibrationResult CalibrateCamera(const std::vector<Image>& images, const BoardSpec& board) {
  board.Check();
  if (images.size() < 3)
    throw InputError({"", 0, 0, "views"}, "camera calibration needs at least 3 views of the board");
  const std::vector<cv::Point3f> board_points = BoardPoints(board);
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (size_t i = 0; i < images.size(); ++i) {
    std::vector<Eigen::Vector2d> found;
    if (!FindBoardCorners(images[i], board, &found)) {
      throw InputError({"image " + std::to_string(i), 0, 0, ""}, "chessboard not found");
    }
    std::vector<cv::Point2f> pts;
    for (const auto& p : found) pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    obj.push_back(board_points);
    img.push_back(pts);
  }
  cv::Mat k, d, per_view;
  std::vector<cv::Mat> rv, tv;
  const cv::Size size(images[0].width, images[0].height);
  CameraCalibrationResult out;
  out.rms_px =
      cv::calibrateCamera(obj, img, size, k, d, rv, tv, cv::noArray(), cv::noArray(), per_view, cv::CALIB_FIX_K3);
  out.intrinsics = FromCv(k, d, size.width, size.height);
  for (int i = 0; i < per_view.rows; ++i) out.view_rms_px.push_back(per_view.at<double>(i));
  return out;
}

ProjectorCalibration CalibrateProjectorCamera(const std::vector<BoardView>& views,
                                              int pw,
                                              int ph,
                                              const ProjectorCalibrationOptions& o) {
  o.Check();
  if (views.size() < 3) {
    throw InputError({"", 0, 0, "views"},
                     "calibration needs at least 3 board poses (5 or more recommended), got " +
                         std::to_string(views.size()) + ": capture more, tilting the board differently each time");
  }
  const std::vector<cv::Point3f> board_points = BoardPoints(o.board);

  const int cw = views[0].white.width, ch = views[0].white.height;
  Correspondences c = Collect(views, board_points, o);
  auto& [obj_cam, cam_pts, obj_both, cam_both, proj_both, reports] = c;

  ProjectorCalibration out;
  const int flags = o.estimate_k3 ? 0 : cv::CALIB_FIX_K3;
  cv::Mat kc, dc, kp, dp;
  std::vector<cv::Mat> rc, tc, rp, tp;
  out.camera_rms_px = cv::calibrateCamera(obj_cam, cam_pts, cv::Size(cw, ch), kc, dc, rc, tc, flags);
  out.projector_rms_px = cv::calibrateCamera(obj_both, proj_both, cv::Size(pw, ph), kp, dp, rp, tp, flags);
  // Joint refinement of both devices with the rigid camera-projector link: on its own, the
  // projector's principal point (far from the centre of the data) is weakly determined; the link
  // to the camera, whose principal point is well determined, pins it down.
  cv::Mat r, t, e, f;
  out.stereo_rms_px =
      cv::stereoCalibrate(obj_both,
                          cam_both,
                          proj_both,
                          kc,
                          dc,
                          kp,
                          dp,
                          cv::Size(cw, ch),
                          r,
                          t,
                          e,
                          f,
                          cv::CALIB_USE_INTRINSIC_GUESS | flags,
                          cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-10));
  // Per-view poses for the refined intrinsics.
  for (size_t i = 0; i < obj_both.size(); ++i) {
    cv::solvePnP(obj_cam[i], cam_pts[i], kc, dc, rc[i], tc[i], true);
    cv::solvePnP(obj_both[i], proj_both[i], kp, dp, rp[i], tp[i], true);
  }
  for (size_t i = 0; i < reports.size(); ++i) {
    reports[i].camera_rms_px = Rms(obj_cam[i], cam_pts[i], rc[i], tc[i], kc, dc);
    reports[i].projector_rms_px = Rms(obj_both[i], proj_both[i], rp[i], tp[i], kp, dp);
  }
  MarkOutliers(&reports, o.outlier_factor);
  out.views = reports;
  Judge(&out);

  Eigen::Matrix3d re;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) re(i, j) = r.at<double>(i, j);
  out.projector_from_camera = Pose(re, Eigen::Vector3d(t.at<double>(0), t.at<double>(1), t.at<double>(2)));
  const Pose camera_from_board = CameraFromWorkbench(rc[0], tc[0], o.board);
  out.camera.name = "camera";
  out.camera.intrinsics = FromCv(kc, dc, cw, ch);
  out.camera.workbench_from_device = o.workbench_from_first_board * camera_from_board.Inverse();
  out.camera.rms_reprojection_error_px = out.camera_rms_px;
  out.projector.name = "projector";
  out.projector.intrinsics = FromCv(kp, dp, pw, ph);
  out.projector.workbench_from_device = out.camera.workbench_from_device * out.projector_from_camera.Inverse();
  out.projector.rms_reprojection_error_px = out.projector_rms_px;
  return out;
}

const char* ToString(CalibrationOutcome outcome) {
  switch (outcome) {
    case CalibrationOutcome::kGood:
      return "good";
    case CalibrationOutcome::kOutlierViews:
      return "outlier poses";
    case CalibrationOutcome::kHighError:
      return "high error";
  }
  return "?";
}

std::string ProjectorCalibration::Report() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  os << "camera RMS " << camera_rms_px << " px, projector RMS " << projector_rms_px << " px, stereo RMS "
     << stereo_rms_px << " px\n";
  const PinholeCamera& p = projector.intrinsics;
  os.precision(2);
  os << "projector fx " << p.fx << " fy " << p.fy << " cx " << p.cx << " cy " << p.cy << "; baseline to camera "
     << projector_from_camera.translation().norm() * 1000 << " mm\n";
  for (const auto& v : views) {
    os.precision(3);
    os << "  " << v.name << ": " << v.corners << " corners, camera " << v.camera_rms_px << " px, projector "
       << v.projector_rms_px << " px" << (v.outlier ? "  <- outlier: recapture or drop this pose" : "") << "\n";
  }
  if (outcome != CalibrationOutcome::kGood) os << ToString(outcome) << ": " << reason << "\n";
  return os.str();
}

}  // namespace sar::calib
