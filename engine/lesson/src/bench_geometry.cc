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

}  // namespace sar::lesson::detail
