#include "sar/calib/validate.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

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

// The centroid of what the projector image shows within 12 px of `near` (a drawn square).
Eigen::Vector2d DrawnAt(const Image& shown, const Eigen::Vector2d& near) {
  double sw = 0, su = 0, sv = 0;
  const int r = 12, cx = static_cast<int>(std::lround(near.x())), cy = static_cast<int>(std::lround(near.y()));
  for (int y = std::max(0, cy - r); y <= std::min(shown.height - 1, cy + r); ++y) {
    for (int x = std::max(0, cx - r); x <= std::min(shown.width - 1, cx + r); ++x) {
      const double w = shown.at(x, y)[0];
      sw += w, su += w * x, sv += w * y;
    }
  }
  return sw > 0 ? Eigen::Vector2d(su / sw, sv / sw) : near;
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
  const Pose workbench_from_board = camera.workbench_from_device * camera_from_board;
  // 2. The projector's pose relative to the board, through the calibration.
  const Pose projector_from_camera = projector.workbench_from_device.Inverse() * camera.workbench_from_device;
  const Pose projector_from_board = projector_from_camera * camera_from_board;
  // 3. The targets: the centres of the white squares between the inner corners. A small square
  //    of light on a white square comes back whole; one on a printed corner comes back weighted
  //    by the black and white quadrants it covers, and its centroid moves (up to 1.4 mm on the
  //    twin). White squares are told from black ones in the camera image lit white.
  std::vector<Eigen::Vector3d> centres;
  std::vector<double> brightness;
  for (int row = 0; row + 1 < board.inner_rows; ++row) {
    for (int col = 0; col + 1 < board.inner_cols; ++col) {
      const Eigen::Vector3d p((col + 0.5) * board.square_m, (row + 0.5) * board.square_m, 0);
      const Eigen::Vector2d px = ck.Project(camera_from_board * p);
      double sum = 0;
      int n = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = static_cast<int>(std::lround(px.x())) + dx, y = static_cast<int>(std::lround(px.y())) + dy;
          if (x < 0 || y < 0 || x >= lit_white.width || y >= lit_white.height) continue;
          sum += lit_white.at(x, y)[0] - unlit.at(x, y)[0];
          ++n;
        }
      centres.push_back(p);
      brightness.push_back(n ? sum / n : 0);
    }
  }
  const double split = (*std::min_element(brightness.begin(), brightness.end()) +
                        *std::max_element(brightness.begin(), brightness.end())) /
                       2;
  std::vector<Eigen::Vector3d> targets;
  for (size_t i = 0; i < centres.size(); ++i)
    if (brightness[i] > split) targets.push_back(centres[i]);
  // 4. Squares of light on the targets, rendered from the projector with
  //    the OpenGL projector model, lens distortion included.
  // Half a board square: large enough (about 18 camera pixels at 1.2 m) that its centroid does
  // not lock to the camera's pixels, small enough to stay on its white square 7 mm off.
  const float side = static_cast<float>(board.square_m / 2);
  std::vector<MeshPrimitive> squares;
  for (const Eigen::Vector3d& p : targets) {
    squares.push_back(Transformed(MakeQuad(side, side), Eigen::Affine3f(Eigen::Translation3f(p.cast<float>()))));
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
  // 5. Where the squares landed: centroids of (lit - unlit) around each target in the camera,
  //    carried onto the board plane.
  const Image lit = capture(report.projected);
  const double window = 0.45 * board.square_m;  // metres on the board, around each target: inside its white square
  const Eigen::Vector3d centre(
      (board.inner_cols - 1) * board.square_m / 2, (board.inner_rows - 1) * board.square_m / 2, 0);
  report.board_distance_m = (camera_from_board * centre).norm();
  report.height_m = (workbench_from_board * centre).z();
  report.workbench_from_board = workbench_from_board;
  std::vector<double> errors;
  std::vector<Eigen::Vector2d> seen_at;  // camera pixel of each target, for the heat map
  for (size_t i = 0; i < targets.size(); ++i) {
    SquareCheck check;
    check.board_m = targets[i].head<2>();
    check.workbench_m = workbench_from_board * targets[i];
    check.projector_px = DrawnAt(report.projected, pk.Project(projector_from_board * targets[i]));
    const Eigen::Vector2d target_px = ck.Project(camera_from_board * targets[i]);
    seen_at.push_back(target_px);
    // Window radius in pixels: how large `window` looks at this target.
    const double px_per_m = ck.fx / (camera_from_board * targets[i]).z();
    const int rad = std::max(3, static_cast<int>(window * px_per_m));
    double sw = 0, su = 0, sv = 0;
    const int tx = static_cast<int>(std::lround(target_px.x())), ty = static_cast<int>(std::lround(target_px.y()));
    for (int y = ty - rad; y <= ty + rad; ++y) {
      for (int x = tx - rad; x <= tx + rad; ++x) {
        if (x < 0 || y < 0 || x >= lit.width || y >= lit.height) continue;
        const double w = std::max(0, lit.at(x, y)[0] - unlit.at(x, y)[0] - 8);  // above the noise
        sw += w, su += w * x, sv += w * y;
      }
    }
    if (sw <= 0) {
      throw InputError({"", 0, 0, "projector"},
                       "validation: the projected square on white square " + std::to_string(i) +
                           " was not seen; is the projector on and the board lit?");
    }
    const Eigen::Vector2d landed = OnBoard(ck, camera_from_board, {su / sw, sv / sw});
    check.offset_mm = (landed - check.board_m) * 1000;
    errors.push_back(check.offset_mm.norm());
    report.squares.push_back(check);
  }
  double sum2 = 0;
  for (double e : errors) sum2 += e * e, report.max_mm = std::max(report.max_mm, e);
  report.rms_mm = std::sqrt(sum2 / errors.size());
  // 6. Heat map: the camera image with a disc per target, green (0 mm) to red (2 mm or more).
  report.heat_map = lit_white;
  for (size_t i = 0; i < errors.size(); ++i) {
    const double t = std::min(1.0, errors[i] / 2.0);
    const uint8_t col[3] = {static_cast<uint8_t>(255 * t), static_cast<uint8_t>(255 * (1 - t)), 0};
    for (int dy = -7; dy <= 7; ++dy)
      for (int dx = -7; dx <= 7; ++dx) {
        const int x = static_cast<int>(seen_at[i].x()) + dx, y = static_cast<int>(seen_at[i].y()) + dy;
        if (dx * dx + dy * dy > 49 || x < 0 || y < 0 || x >= lit.width || y >= lit.height) continue;
        uint8_t* p = report.heat_map.at(x, y);
        p[0] = col[0], p[1] = col[1], p[2] = col[2];
      }
  }
  return report;
}

namespace {

// Whether the workbench point `p` lies in `device`'s image, `inset_px` inside its edges. The
// normalised bound keeps points far outside from wrapping back in through the lens model.
bool Sees(const DeviceCalibration& device, const Eigen::Vector3d& p, double inset_px) {
  const Eigen::Vector3d q = device.workbench_from_device.Inverse() * p;
  if (q.z() <= 0.05 || std::abs(q.x() / q.z()) > 1.5 || std::abs(q.y() / q.z()) > 1.5) return false;
  const Eigen::Vector2d px = device.intrinsics.Project(q);
  return px.x() >= inset_px && px.y() >= inset_px && px.x() <= device.intrinsics.width - 1 - inset_px &&
         px.y() <= device.intrinsics.height - 1 - inset_px;
}

}  // namespace

std::vector<BoardPlacement> VolumePlan(const DeviceCalibration& camera,
                                       const DeviceCalibration& projector,
                                       const BoardSpec& board,
                                       const std::vector<double>& heights_m,
                                       int grid) {
  board.Check();
  if (grid < 1) throw InputError({"", 0, 0, "grid"}, "the validation grid needs at least 1 place per side");
  for (const double h : heights_m) {
    if (!(h >= 0 && h <= 1.0))
      throw InputError({"", 0, 0, "heights"}, "validation heights are metres above the bench, from 0 to 1");
  }
  // The board's outline about the centre of its inner corners: the outer squares and a
  // one-square border beyond the outermost corners.
  const double hx = ((board.inner_cols - 1) / 2.0 + 2) * board.square_m;
  const double hy = ((board.inner_rows - 1) / 2.0 + 2) * board.square_m;
  std::vector<BoardPlacement> plan;
  for (const double h : heights_m) {
    std::vector<Eigen::Vector2d> fits;
    const double step = 0.01;
    for (double y = -1.5; y <= 1.5; y += step) {
      for (double x = -1.5; x <= 1.5; x += step) {
        bool ok = true;
        for (int i = -2; i <= 2 && ok; ++i) {
          for (int j = -2; j <= 2 && ok; ++j) {
            if (std::abs(i) != 2 && std::abs(j) != 2) continue;  // the outline only
            const Eigen::Vector3d p(x + hx * i / 2, y + hy * j / 2, h);
            ok = Sees(camera, p, 5) && Sees(projector, p, 5);
          }
        }
        if (ok) fits.emplace_back(x, y);
      }
    }
    if (fits.empty()) {
      std::ostringstream m;
      m << "validation: at " << h * 100 << " cm above the bench the board fits inside neither the projector's nor "
        << "the camera's image; lower the heights or use a smaller board";
      throw InputError({"", 0, 0, "heights"}, m.str());
    }
    Eigen::AlignedBox2d box;
    for (const auto& f : fits) box.extend(f);
    for (int j = grid - 1; j >= 0; --j) {  // far row first: the order a person lays them
      for (int i = 0; i < grid; ++i) {
        const double u = grid == 1 ? 0.5 : static_cast<double>(i) / (grid - 1);
        const double v = grid == 1 ? 0.5 : static_cast<double>(j) / (grid - 1);
        const Eigen::Vector2d want = box.min() + (box.max() - box.min()).cwiseProduct(Eigen::Vector2d(u, v));
        const auto best = std::min_element(fits.begin(), fits.end(), [&](const auto& a, const auto& b) {
          return (a - want).squaredNorm() < (b - want).squaredNorm();
        });
        plan.push_back({*best, h});
      }
    }
  }
  return plan;
}

VolumeReport ValidateVolume(const DeviceCalibration& camera,
                            const DeviceCalibration& projector,
                            const BoardSpec& board,
                            const std::vector<BoardPlacement>& plan,
                            gfx::Platform& platform,
                            const std::function<bool(size_t)>& place,
                            const std::function<Image(const Image&)>& capture) {
  VolumeReport report;
  std::vector<double> all;
  std::map<double, size_t> index;  // plan height -> entry of report.heights
  std::vector<std::vector<double>> per_height;
  for (size_t i = 0; i < plan.size(); ++i) {
    if (!place(i)) break;
    report.plan.push_back(plan[i]);
    report.boards.push_back(ValidateCalibration(camera, projector, board, platform, capture));
    const ValidationReport& b = report.boards.back();
    auto [it, added] = index.try_emplace(plan[i].height_m, report.heights.size());
    if (added) {
      report.heights.push_back({plan[i].height_m, 0, 0, {}});
      per_height.emplace_back();
    }
    HeightFigures& h = report.heights[it->second];
    h.measured_height_m += b.height_m;
    ++h.boards;
    for (const SquareCheck& c : b.squares) {
      per_height[it->second].push_back(c.offset_mm.norm());
      all.push_back(c.offset_mm.norm());
    }
  }
  for (size_t k = 0; k < report.heights.size(); ++k) {
    report.heights[k].measured_height_m /= report.heights[k].boards;
    report.heights[k].error_mm = Summarise(per_height[k]);
  }
  report.error_mm = Summarise(all);
  return report;
}

std::string VolumeReport::Text() const {
  std::ostringstream o;
  o << std::fixed << std::setprecision(2);
  for (const HeightFigures& h : heights) {
    o << "  " << std::setw(5) << h.height_m * 100 << " cm (measured " << h.measured_height_m * 100 << " cm, "
      << h.boards << (h.boards == 1 ? " board, " : " boards, ") << h.error_mm.count << " squares): median "
      << h.error_mm.median << " mm, p95 " << h.error_mm.p95 << " mm, max " << h.error_mm.max << " mm\n";
  }
  o << "  all heights (" << error_mm.count << " squares): median " << error_mm.median << " mm, p95 " << error_mm.p95
    << " mm, max " << error_mm.max << " mm\n";
  return o.str();
}

Image VolumeReport::ErrorMaps(double red_mm) const {
  Eigen::AlignedBox2d area;
  for (const ValidationReport& b : boards)
    for (const SquareCheck& c : b.squares) area.extend(c.workbench_m.head<2>());
  if (area.isEmpty() || heights.empty()) return {};
  const double margin = 0.03, px_per_m = 1000;  // 1 px per mm
  const int w = static_cast<int>((area.sizes().x() + 2 * margin) * px_per_m);
  const int panel_h = static_cast<int>((area.sizes().y() + 2 * margin) * px_per_m), title = 28;
  const int cols = heights.size() > 1 ? 2 : 1, rows = static_cast<int>((heights.size() + cols - 1) / cols);
  Image out(w * cols, (panel_h + title) * rows + title);
  cv::Mat m(out.height, out.width, CV_8UC4, out.rgba.data());
  m.setTo(cv::Scalar(40, 40, 40, 255));
  std::ostringstream legend;
  legend << "the bench from above, x right, y away from the operator; green 0 mm .. red " << red_mm
         << " mm or more; lines: offsets x 50";
  cv::putText(m, legend.str(), {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(200, 200, 200, 255), 1, cv::LINE_AA);
  for (size_t k = 0; k < heights.size(); ++k) {
    const int top = title + static_cast<int>(k / cols) * (panel_h + title), left = static_cast<int>(k % cols) * w;
    std::ostringstream t;
    t << std::fixed << std::setprecision(2) << heights[k].height_m * 100 << " cm: median " << heights[k].error_mm.median
      << " mm, p95 " << heights[k].error_mm.p95 << " mm, max " << heights[k].error_mm.max << " mm";
    cv::putText(m,
                t.str(),
                {left + 8, top + 20},
                cv::FONT_HERSHEY_SIMPLEX,
                0.55,
                cv::Scalar(255, 255, 255, 255),
                1,
                cv::LINE_AA);
    cv::rectangle(m, {left, top + title}, {left + w - 1, top + title + panel_h - 1}, cv::Scalar(90, 90, 90, 255));
    const auto at = [&](const Eigen::Vector2d& p) {
      return cv::Point2d(left + (p.x() - area.min().x() + margin) * px_per_m,
                         top + title + (area.max().y() + margin - p.y()) * px_per_m);
    };
    for (size_t i = 0; i < boards.size(); ++i) {
      if (plan[i].height_m != heights[k].height_m) continue;
      for (const SquareCheck& c : boards[i].squares) {
        const double e = std::min(1.0, c.offset_mm.norm() / red_mm);
        const cv::Point2d p = at(c.workbench_m.head<2>());
        cv::circle(m, p, 5, cv::Scalar(255 * e, 255 * (1 - e), 0, 255), cv::FILLED, cv::LINE_AA);
        // The offset, 50 x larger (1 mm: 5 cm on the bench, 50 px), in the board's axes.
        const Eigen::Matrix3d r = boards[i].workbench_from_board.RotationMatrix();
        const Eigen::Vector2d d = (r * Eigen::Vector3d(c.offset_mm.x(), c.offset_mm.y(), 0)).head<2>() * 0.05;
        cv::line(m, p, at(c.workbench_m.head<2>() + d), cv::Scalar(255, 255, 255, 255), 1, cv::LINE_AA);
      }
    }
  }
  return out;
}

}  // namespace sar::calib
