#include "bench_geometry.h"

namespace sar::lesson::detail {

std::vector<Eigen::Vector3d> Corners(const Placement& p) {
  const double hx = p.size_mm.x() / 2000, hy = p.size_mm.y() / 2000;
  std::vector<Eigen::Vector3d> c;
  for (auto [sx, sy] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
    c.push_back(p.workbench_from_panel * Eigen::Vector3d(sx * hx, sy * hy, 0));
  }
  return c;
}

Pose WorkbenchFrom(const Lesson& lesson, const std::string& relative_to) {
  const Part* part = relative_to.empty() ? nullptr : lesson.FindPart(relative_to);
  return part ? part->workbench_from_part : Pose();
}

std::vector<Eigen::Vector3d> HighlightPoints(const Lesson& lesson, const Highlight& h) {
  const Pose wb = WorkbenchFrom(lesson, h.relative_to);
  if (h.kind == Highlight::Kind::kArrow) return {wb * h.from, wb * h.to};
  const Eigen::Vector3d half = h.size_mm / 2000;
  std::vector<Eigen::Vector3d> points;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1 ? 1 : -1) * half.x(), (c & 2 ? 1 : -1) * half.y(), (c & 4 ? 1 : -1) * half.z());
    points.push_back(wb * (h.parent_from_highlight * corner));
  }
  return points;
}

Sighting Sight(const View& view, const Eigen::Vector3d& workbench_point, double min_m, double max_m) {
  const Eigen::Vector3d in_cam = view.camera_from_workbench * workbench_point;
  Sighting s;
  if (in_cam.z() <= 0) return s;
  s.pixel = view.intrinsics.Project(in_cam);
  s.seen = view.intrinsics.InImage(s.pixel) && in_cam.z() >= min_m && in_cam.z() <= max_m;
  return s;
}

std::vector<Eigen::Vector2d> BenchFootprint(const View& view, double max_m, int per_side) {
  const PinholeCamera& k = view.intrinsics;
  const Pose workbench_from_camera = view.camera_from_workbench.Inverse();
  const Eigen::Vector3d& eye = workbench_from_camera.translation();
  const double w = k.width - 0.5, h = k.height - 0.5;
  const Eigen::Vector2d corners[4] = {{-0.5, -0.5}, {w, -0.5}, {w, h}, {-0.5, h}};
  std::vector<Eigen::Vector2d> outline;
  for (int side = 0; side < 4; ++side) {
    for (int i = 0; i < per_side; ++i) {
      const Eigen::Vector2d px = corners[side] + (corners[(side + 1) % 4] - corners[side]) * i / per_side;
      const std::optional<Eigen::Vector3d> ray = k.Unproject(px);
      if (!ray) continue;
      const Eigen::Vector3d d = workbench_from_camera.RotationMatrix() * *ray;  // z = 1 in the camera
      if (d.z() >= -1e-9) continue;
      const double t = -eye.z() / d.z();
      if (t > max_m) continue;  // t is the distance along the optical axis: the ray has z = 1 there
      outline.push_back((eye + t * d).head<2>());
    }
  }
  return outline;
}

}  // namespace sar::lesson::detail
