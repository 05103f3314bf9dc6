#include "sar/sim/scan_path.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "sar/assets/rests.h"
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
Pose PartAtStart(const ScanPath& p) { return Pose(Eigen::Quaterniond::Identity(), p.centre) * p.rest; }

// 2-D convex hull (Andrew's monotone chain), counter-clockwise.
std::vector<Eigen::Vector2d> Hull(std::vector<Eigen::Vector2d> pts) {
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  if (pts.size() < 3) return pts;
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  std::vector<Eigen::Vector2d> h(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); h[k++] = pts[i++]) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; h[k++] = pts[--i]) {
    while (k >= t && cross(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
  }
  h.resize(k - 1);
  return h;
}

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

namespace {

// How far inside the hull of its foot (the vertices within half a millimetre of its lowest, laid
// by `r`) the centroid lies: at least 2 mm inside, the part rests so when set down with care.
double InsideFoot(const std::vector<Eigen::Vector3f>& vertices,
                  const Eigen::Vector3d& centroid,
                  const Eigen::Matrix3d& r) {
  double low = std::numeric_limits<double>::max();
  for (const auto& v : vertices) low = std::min(low, (r * v.cast<double>()).z());
  std::vector<Eigen::Vector2d> foot;
  for (const auto& v : vertices) {
    const Eigen::Vector3d q = r * v.cast<double>();
    if (q.z() < low + 0.0005) foot.push_back(q.head<2>());
  }
  const std::vector<Eigen::Vector2d> hull = Hull(foot);
  if (hull.size() < 3) return -1;
  const Eigen::Vector2d c = (r * centroid).head<2>();
  double inside = std::numeric_limits<double>::max();
  for (size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d e = hull[(i + 1) % hull.size()] - hull[i];
    inside = std::min(inside, (e.x() * (c - hull[i]).y() - e.y() * (c - hull[i]).x()) / e.norm());
  }
  return inside;
}

// The part laid by `r`, lowered onto the bench with its centroid over the centre.
Pose Placed(const std::vector<Eigen::Vector3f>& vertices, const Eigen::Vector3d& centroid, const Eigen::Matrix3d& r) {
  double low = std::numeric_limits<double>::max();
  for (const auto& v : vertices) low = std::min(low, (r * v.cast<double>()).z());
  const Eigen::Vector3d c = r * centroid;
  return Pose(Eigen::Quaterniond(r), Eigen::Vector3d(-c.x(), -c.y(), -low));
}

MeshPrimitive AllOf(const Mesh& part) {
  MeshPrimitive all;
  for (const MeshPrimitive& p : part.primitives) {
    const auto base = static_cast<uint32_t>(all.positions.size());
    all.positions.insert(all.positions.end(), p.positions.begin(), p.positions.end());
    for (uint32_t i : p.indices) all.indices.push_back(base + i);
  }
  return all;
}

}  // namespace

Pose TurnedOver(const Mesh& part, std::string* why) {
  const MeshPrimitive all = AllOf(part);
  SAR_CHECK_MSG(!all.positions.empty() && !all.indices.empty(), "TurnedOver: a part without faces");
  const Eigen::Vector3d centroid = VolumeCentroid(all);
  struct Turn {
    const char* name;
    Eigen::AngleAxisd r;
  };
  const Turn turns[] = {
      {"upside down (half a turn about x)", Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())},
      {"upside down (half a turn about y)", Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())},
      {"on its side (a quarter turn about x)", Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX())},
      {"on its side (a quarter turn about -x)", Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX())},
      {"on its side (a quarter turn about y)", Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY())},
      {"on its side (a quarter turn about -y)", Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY())}};
  for (const Turn& t : turns) {
    const Eigen::Matrix3d r = t.r.toRotationMatrix();
    if (InsideFoot(all.positions, centroid, r) >= 0.002) {
      if (why) *why = t.name;
      return Placed(all.positions, centroid, r);
    }
  }
  if (why) *why = "upside down (half a turn about x), though it does not rest stably so";
  return Placed(all.positions, centroid, turns[0].r.toRotationMatrix());
}

Pose LaidAsAsked(const Mesh& part, const Eigen::Vector3d& wanted_down, std::string* why) {
  const MeshPrimitive all = AllOf(part);
  SAR_CHECK_MSG(!all.positions.empty(), "LaidAsAsked: a part without vertices");
  const Eigen::Vector3d centroid = VolumeCentroid(all);
  const Eigen::Vector3d wanted = wanted_down.normalized();
  // The operator turns it by half or quarter turns about the part's own axes where the turn
  // asked for is one (within 20 degrees); else sets it down with the side asked for down, which
  // settles onto the face it meets. It stays when its centroid is over its foot there; else it
  // rolls to the nearest of its rests (set down with care: a rest few drops land on counts).
  Eigen::Vector3d down = SettledDown(all.positions, wanted);
  std::string how = "as asked";
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector3d a = Eigen::Vector3d::Unit(axis);
    if (a.dot(wanted) < 0) a = -a;
    if (a.dot(wanted) > std::cos(20 * M_PI / 180) &&
        InsideFoot(all.positions, centroid, LaidWithDown(a).toRotationMatrix()) >= 0.002) {
      down = a;
      how = "as asked, turned about its own axes";
    }
  }
  if (InsideFoot(all.positions, centroid, LaidWithDown(down).toRotationMatrix()) < 0.002) {
    const std::vector<BenchRest> rests = BenchRests(all.positions, centroid, 0.002);
    SAR_CHECK_MSG(!rests.empty(), "LaidAsAsked: a part with no rest");
    const BenchRest* best = &rests[0];
    for (const BenchRest& r : rests) {
      if (r.down.dot(wanted) > best->down.dot(wanted)) best = &r;
    }
    down = SettledDown(all.positions, best->down);
    char line[160];
    std::snprintf(line,
                  sizeof line,
                  "it does not rest so, and rolls to its rest nearest it (of %zu; %.0f %% of drops land so)",
                  rests.size(),
                  100 * best->share);
    how = line;
  }
  if (why) {
    char line[300];
    std::snprintf(line,
                  sizeof line,
                  "%s, %.0f degrees from the turn asked for",
                  how.c_str(),
                  std::acos(std::clamp(down.dot(wanted), -1.0, 1.0)) * 180 / M_PI);
    *why = line;
  }
  return Placed(all.positions, centroid, LaidWithDown(down).toRotationMatrix());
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
