// The twin's truth: the rig file's devices moved by the mounting tolerances (docs/rig.md, "Truth
// and belief").
#include <random>

#include "sar/sim/simulator.h"

namespace sar::sim {
namespace {

// Uniform in [-1, 1], from the 53 high bits (the same on every standard library).
double Symmetric(std::mt19937_64& g) { return 2.0 * static_cast<double>(g() >> 11) * 0x1.0p-53 - 1.0; }

Pose Moved(const Pose& workbench_from_device, const rig::Mounting& m, std::mt19937_64& g) {
  const double r = m.rotation_deg * M_PI / 180.0;
  const Eigen::Vector3d axis_angle(r * Symmetric(g), r * Symmetric(g), r * Symmetric(g));
  const Eigen::Vector3d shift(
      m.translation_m * Symmetric(g), m.translation_m * Symmetric(g), m.translation_m * Symmetric(g));
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  if (axis_angle.norm() > 0) q = Eigen::Quaterniond(Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized()));
  // The device turns about its own centre and shifts in the workbench frame.
  return Pose(Eigen::Quaterniond::Identity(), shift) * workbench_from_device * Pose(q, Eigen::Vector3d::Zero());
}

PinholeCamera Scaled(PinholeCamera k, double focal_fraction, double principal_px, std::mt19937_64& g) {
  const double s = 1.0 + focal_fraction * Symmetric(g);  // a focal length: fx and fy together
  k.fx *= s;
  k.fy *= s;
  k.skew *= s;
  k.cx += principal_px * Symmetric(g);
  k.cy += principal_px * Symmetric(g);
  return k;
}

}  // namespace

rig::Rig TwinTruth(const rig::Rig& belief) {
  rig::Rig truth = belief;
  // Without a calibration the runtime believes the rig file's values, and tests may have moved
  // them: they are the design. With one, the design is what the file drew.
  const rig::TwinDesign design =
      belief.calibration.empty()
          ? rig::TwinDesign{{belief.projector.intrinsics, belief.projector.workbench_from_device},
                            {belief.camera.intrinsics, belief.camera.workbench_from_device},
                            {belief.depth.intrinsics, belief.depth.workbench_from_device}}
          : belief.scene.design;
  const rig::Mounting& m = belief.scene.mounting;
  std::mt19937_64 g(belief.seed * 0x2545F4914F6CDD1Dull + 0x7A11);
  // One draw order, whatever is zero, so that changing one tolerance moves nothing else.
  truth.projector.intrinsics = Scaled(design.projector.intrinsics, m.focal_fraction, m.principal_px, g);
  truth.projector.workbench_from_device = Moved(design.projector.workbench_from_device, m, g);
  truth.camera.intrinsics = Scaled(design.camera.intrinsics, m.focal_fraction, m.principal_px, g);
  truth.camera.workbench_from_device = Moved(design.camera.workbench_from_device, m, g);
  truth.depth.intrinsics = Scaled(design.depth.intrinsics, m.depth_focal_fraction, 0.0, g);
  truth.depth.workbench_from_device = Moved(design.depth.workbench_from_device, m, g);
  truth.depth.correction.reset();  // belief: the twin's sensor has its fixed error, uncorrected
  truth.scene.design = design;
  return truth;
}

}  // namespace sar::sim

namespace sar::sim {

std::optional<Eigen::Vector2d> WhereLightLands(const rig::ProjectorDevice& projector,
                                               const Eigen::Vector2d& px,
                                               const Pose& workbench_from_plane) {
  const auto ray = projector.intrinsics.Unproject(px);
  if (!ray) return std::nullopt;
  const Pose plane_from_device = workbench_from_plane.Inverse() * projector.workbench_from_device;
  const Eigen::Vector3d& o = plane_from_device.translation();
  const Eigen::Vector3d d = plane_from_device.RotationMatrix() * *ray;
  if (std::abs(d.z()) < 1e-9 || -o.z() / d.z() <= 0) return std::nullopt;
  return Eigen::Vector2d((o + d * (-o.z() / d.z())).head<2>());
}

std::optional<Eigen::Vector3d> LightOffsetFromSquare(const rig::ProjectorDevice& projector,
                                                     const Eigen::Vector2d& px,
                                                     const Pose& workbench_from_face,
                                                     double square_m,
                                                     const Eigen::Vector3d& near) {
  const auto lands = WhereLightLands(projector, px, workbench_from_face);
  if (!lands) return std::nullopt;
  const Eigen::Vector3d q = workbench_from_face.Inverse() * near;
  const auto centre = [&](double v) { return (std::round(v / square_m - 0.5) + 0.5) * square_m; };
  const Eigen::Vector2d d = *lands - Eigen::Vector2d(centre(q.x()), centre(q.y()));
  return workbench_from_face.RotationMatrix() * Eigen::Vector3d(d.x(), d.y(), 0);
}

std::vector<OverlayErrorAtHeight> OverlayError(const rig::ProjectorDevice& truth,
                                               const rig::ProjectorDevice& belief,
                                               const std::vector<double>& heights_m,
                                               const Eigen::AlignedBox2d& area,
                                               double step_m) {
  std::vector<OverlayErrorAtHeight> out;
  const Pose device_from_workbench = belief.workbench_from_device.Inverse();
  const PinholeCamera& bk = belief.intrinsics;
  for (const double z : heights_m) {
    OverlayErrorAtHeight h;
    h.height_m = z;
    for (double y = area.min().y(); y <= area.max().y() + 1e-9; y += step_m) {
      for (double x = area.min().x(); x <= area.max().x() + 1e-9; x += step_m) {
        const Eigen::Vector3d p(x, y, z);
        const Eigen::Vector3d in_device = device_from_workbench * p;
        if (in_device.z() <= 0) continue;
        const Eigen::Vector2d px = bk.Project(in_device);  // where the runtime draws p
        if (px.x() < 0 || px.y() < 0 || px.x() > bk.width - 1 || px.y() > bk.height - 1) continue;
        // Where that pixel's light really goes.
        const auto lands = WhereLightLands(truth, px, Pose(Eigen::Quaterniond::Identity(), {0, 0, z}));
        if (!lands) continue;
        h.points.push_back(p);
        h.error_m.push_back((*lands - p.head<2>()).norm());
      }
    }
    out.push_back(std::move(h));
  }
  return out;
}

}  // namespace sar::sim
