#include "sar/sim/scan_path.h"

#include <cmath>

#include "sar/camera/gl_projection.h"
#include "sar/core/error.h"
#include "sar/core/yaml.h"

namespace sar::sim {

ScanPathKind ParseScanPathKind(const std::string& name) {
  if (name == "turntable") return ScanPathKind::kTurntable;
  if (name == "handheld") return ScanPathKind::kHandHeld;
  throw InputError({"", 0, 0, "--trajectory"}, UnknownValueMessage("scan trajectory", name, {"turntable", "handheld"}));
}

void ScanPath::Check() const {
  SAR_CHECK_MSG(frames >= 1 && distance_m > 0 && elevation_deg > 0 && elevation_deg < 90, "scan path");
}

namespace {

// Where the part stands at the start, on the turntable.
Pose PartAtStart(const ScanPath& p) { return Pose(Eigen::Quaterniond::Identity(), p.centre); }

Pose SensorPose(const ScanPath& p, int k) {
  const double a = 2 * M_PI * k / p.frames;
  const Eigen::Vector3d aim = p.centre + Eigen::Vector3d(0, 0, p.aim_height_m);
  if (p.kind == ScanPathKind::kTurntable) {
    const double e = p.elevation_deg * M_PI / 180;
    return LookAt(aim + p.distance_m * Eigen::Vector3d(0, -std::cos(e), std::sin(e)), aim, {0, 0, 1});
  }
  // Hand-held: once round, the height bobbing by 12 degrees and the distance by 3 cm, the aim
  // wandering by a centimetre.
  const double e = (p.elevation_deg + 12 * std::sin(2 * a)) * M_PI / 180;
  const double dist = p.distance_m + 0.03 * std::sin(3 * a);
  const double az = a - M_PI / 2;
  const Eigen::Vector3d eye =
      aim + dist * Eigen::Vector3d(std::cos(e) * std::cos(az), std::cos(e) * std::sin(az), std::sin(e));
  const Eigen::Vector3d wander(0.01 * std::sin(5 * a + 1), 0.01 * std::cos(4 * a), 0.005 * std::sin(7 * a));
  return LookAt(eye, aim + wander, {0, 0, 1});
}

}  // namespace

ScanCapture CaptureScan(Simulator& sim, const ScanPath& p, int k, bool color) {
  p.Check();
  ScanCapture c;
  c.workbench_from_depth = SensorPose(p, k);
  c.workbench_from_part = PartAtStart(p);
  if (p.kind == ScanPathKind::kTurntable) {
    const double a = 2 * M_PI * k / p.frames;
    const Pose turn(Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ())), Eigen::Vector3d::Zero());
    const Pose to_centre(Eigen::Quaterniond::Identity(), p.centre);
    c.workbench_from_part = to_centre * turn * to_centre.Inverse() * c.workbench_from_part;
  }
  sim.SetPartPose(p.part, c.workbench_from_part);
  sim.SetDepthSensorPose(c.workbench_from_depth);
  const double t = k / 30.0;
  c.depth = sim.RenderDepth(t, static_cast<uint64_t>(k));
  c.depth.index = static_cast<uint64_t>(k);
  c.depth.timestamp_s = t;
  if (color) {
    sim.SetCameraPose(c.workbench_from_depth * p.depth_from_camera);
    c.color = sim.RenderCamera(Image(), t, static_cast<uint64_t>(k)).frame;
    c.color.index = static_cast<uint64_t>(k);
    c.color.timestamp_s = t;
  }
  return c;
}

DepthFrame CaptureEmptyScene(Simulator& sim, const ScanPath& p, int k) {
  const Pose keep = sim.PartPose(p.part);
  sim.SetPartPose(p.part, Pose(Eigen::Quaterniond::Identity(), {0, 0, -10}));
  sim.SetDepthSensorPose(SensorPose(p, 0));
  DepthFrame f = sim.RenderDepth(0, 100000 + static_cast<uint64_t>(k));
  sim.SetPartPose(p.part, keep);
  return f;
}

}  // namespace sar::sim
