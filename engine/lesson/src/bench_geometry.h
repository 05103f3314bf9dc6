#pragma once
// Where a lesson's items lie on the bench, and what a device's view covers of them: shared by the
// check (check.cc) and the top view (top_view.cc). Private to the lesson module.

#include <Eigen/Geometry>
#include <vector>

#include "sar/lesson/lesson.h"
#include "sar/scene/scene_renderer.h"

namespace sar::lesson::detail {

/// The four corners of a placement in the workbench frame.
std::vector<Eigen::Vector3d> Corners(const Placement& p);

/// Where content relative to `relative_to` stands when nothing tracks the part: the part's
/// fixture pose (identity for "" or an unknown part).
Pose WorkbenchFrom(const Lesson& lesson, const std::string& relative_to);

/// A highlight's points in the workbench frame at its part's fixture pose: a box's 8 corners, an
/// arrow's two ends.
std::vector<Eigen::Vector3d> HighlightPoints(const Lesson& lesson, const Highlight& h);

/// A workbench point as `view` sees it: its pixel, and whether it lies on the image and between
/// `min_m` and `max_m` along the optical axis.
struct Sighting {
  Eigen::Vector2d pixel = {-1, -1};
  bool seen = false;
};
Sighting Sight(const View& view, const Eigen::Vector3d& workbench_point, double min_m = 0, double max_m = 1e9);

/// The outline of what `view` covers of the bench plane z = 0 (workbench frame), from rays along
/// its image border; rays that miss the plane, or meet it farther than `max_m`, are left out.
std::vector<Eigen::Vector2d> BenchFootprint(const View& view, double max_m, int per_side = 32);

}  // namespace sar::lesson::detail
