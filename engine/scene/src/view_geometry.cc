#include "sar/scene/view_geometry.h"

#include <optional>

namespace sar {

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

}  // namespace sar
