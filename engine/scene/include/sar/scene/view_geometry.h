#pragma once
// What a camera or projector (a View) sees of the bench: where a workbench point lands on its
// image, and the outline of what it covers of the bench plane. Lesson checks, the top view and
// the bench check (`sar rig check`) draw and warn with these.

#include <Eigen/Core>
#include <vector>

#include "sar/scene/scene_renderer.h"

namespace sar {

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

}  // namespace sar
