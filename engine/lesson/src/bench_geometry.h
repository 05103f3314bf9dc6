#pragma once
// Where a lesson's items lie on the bench, and what a device's view covers of them: shared by the
// check (check.cc) and the top view (top_view.cc). Private to the lesson module.

#include <Eigen/Geometry>
#include <vector>

#include "sar/lesson/lesson.h"
#include "sar/scene/scene_renderer.h"
#include "sar/scene/view_geometry.h"

namespace sar::lesson::detail {

/// The four corners of a placement in the workbench frame.
std::vector<Eigen::Vector3d> Corners(const Placement& p);

/// Where content relative to `relative_to` stands when nothing tracks the part: the part's
/// fixture pose (identity for "" or an unknown part).
Pose WorkbenchFrom(const Lesson& lesson, const std::string& relative_to);

/// A highlight's points in the workbench frame at its part's fixture pose: a box's 8 corners, an
/// arrow's two ends.
std::vector<Eigen::Vector3d> HighlightPoints(const Lesson& lesson, const Highlight& h);

}  // namespace sar::lesson::detail
