#include "sar/rig/rig.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "sar/camera/calibration_file.h"
#include "sar/camera/gl_projection.h"
#include "sar/core/paths.h"
#include "sar/core/yaml.h"

#ifndef SAR_CONTENT_DIR
#define SAR_CONTENT_DIR "content"
#endif

namespace sar::rig {

bool SimScene::FingertipAt(double t, Eigen::Vector3d* tip) const {
  if (hand.empty()) return false;
  if (t <= hand.front().t_s) {
    *tip = hand.front().fingertip;
    return true;
  }
  for (size_t i = 1; i < hand.size(); ++i) {
    if (t <= hand[i].t_s) {
      const double a = (t - hand[i - 1].t_s) / std::max(1e-9, hand[i].t_s - hand[i - 1].t_s);
      *tip = (1 - a) * hand[i - 1].fingertip + a * hand[i].fingertip;
      return true;
    }
  }
  *tip = hand.back().fingertip;
  return true;
}

std::vector<Pose> CalibrationBoardPoses(const Chessboard& b, const Eigen::Vector3d& c) {
  // With small tilts, focal length, principal point and board distance trade off against each
  // other (the projector's cy drifted by 90 px with tilts of 25 degrees at one height).
  const double tilts[][6] = {{0, 0, 0, 0, 0, 0},
                             {-0.12, -0.03, 0.12, 38, 0, 0},
                             {0.12, -0.01, 0.14, 30, 25, 0},
                             {0.0, 0.05, 0.14, 10, -40, 0},
                             {-0.08, -0.07, 0.14, 20, 35, 15},
                             {0.10, 0.07, 0.12, 40, 0, -20},
                             {0.0, -0.03, 0.25, 10, -15, 30},
                             {-0.05, 0.03, 0.18, 25, -30, -10}};
  const Eigen::Vector3d c_board((b.inner_cols - 1) * b.square_m / 2, (b.inner_rows - 1) * b.square_m / 2, 0);
  std::vector<Pose> poses;
  for (const auto& t : tilts) {
    const double d = M_PI / 180;
    poses.push_back(Pose::FromEulerXyz(t[3] * d, t[4] * d, t[5] * d, c + Eigen::Vector3d(t[0], t[1], t[2])) *
                    Pose({Eigen::Quaterniond::Identity()}, -c_board));
  }
  return poses;
}

void ApplyCalibration(const CalibrationFile& file, Rig* rig) {
  const auto set = [&](const char* name, PinholeCamera* k, Pose* pose) {
    if (const DeviceCalibration* d = file.Find(name)) {
      *k = d->intrinsics;
      *pose = d->workbench_from_device;
    }
  };
  set("projector", &rig->projector.intrinsics, &rig->projector.workbench_from_device);
  set("camera", &rig->camera.intrinsics, &rig->camera.workbench_from_device);
  set("sensor", &rig->depth.intrinsics, &rig->depth.workbench_from_device);
  if (const DeviceCalibration* d = file.Find("sensor")) rig->depth.correction = d->depth_correction;
  rig->calibrated = true;
}

CalibrationFile CalibrationOf(const Rig& rig) {
  CalibrationFile f;
  f.devices = {{"projector", rig.projector.intrinsics, rig.projector.workbench_from_device, {}},
               {"camera", rig.camera.intrinsics, rig.camera.workbench_from_device, {}},
               {"sensor", rig.depth.intrinsics, rig.depth.workbench_from_device, {}, rig.depth.correction}};
  return f;
}

Rig AsDrawn(Rig rig) {
  const TwinDesign& d = rig.scene.design;
  rig.projector.intrinsics = d.projector.intrinsics;
  rig.projector.workbench_from_device = d.projector.workbench_from_device;
  rig.camera.intrinsics = d.camera.intrinsics;
  rig.camera.workbench_from_device = d.camera.workbench_from_device;
  rig.depth.intrinsics = d.depth.intrinsics;
  rig.depth.workbench_from_device = d.depth.workbench_from_device;
  rig.depth.correction.reset();
  rig.scene.mounting = Mounting();
  rig.calibration.clear();
  rig.calibrated = true;
  return rig;
}

const std::vector<std::string>& CameraControlNames() {
  static const std::vector<std::string> names = {
      "auto_exposure", "exposure", "gain", "autofocus", "focus", "auto_white_balance", "white_balance"};
  return names;
}

Pose WorkbenchFromFirstBoard(const Chessboard& board) {
  return CalibrationBoardPoses(board)[0] * Pose(Eigen::Quaterniond::Identity(), {0, 0, Chessboard::kThicknessM});
}

Rig WithOnlyTheBoard(Rig rig) {
  rig.scene.parts.clear();
  rig.scene.bins.clear();
  rig.scene.hand.clear();
  return rig;
}

std::string DefaultRigPath() {
  const char* dir = std::getenv("SAR_CONTENT_DIR");
  return std::string(dir ? dir : SAR_CONTENT_DIR) + "/sim/rig.yaml";
}

namespace {

Eigen::Vector3d Albedo(const YamlNode& n) {
  const Eigen::Vector3d a = n.AsVector3();
  if (a.minCoeff() < 0 || a.maxCoeff() > 1) n.Fail("albedo values must lie between 0 and 1");
  return a;
}

Pose DevicePose(const YamlNode& d) {
  if (d.Has("look_at") && d.Has("workbench_from_device"))
    d["look_at"].Fail("give look_at or workbench_from_device, not both");
  if (auto l = d.Find("look_at")) {
    l->CheckKeys({"eye", "target", "up"});
    const Eigen::Vector3d eye = (*l)["eye"].AsVector3(), target = (*l)["target"].AsVector3();
    const Eigen::Vector3d up = l->Has("up") ? (*l)["up"].AsVector3() : Eigen::Vector3d::UnitY();
    if ((target - eye).norm() < 1e-6) l->Fail("eye and target coincide");
    if ((target - eye).normalized().cross(up.normalized()).norm() < 1e-3)
      l->Fail("up is parallel to the viewing direction");
    return LookAt(eye, target, up);
  }
  return ParsePose(d["workbench_from_device"]);
}

// Intrinsics and pose, inline or from a calibration file (`calibration: file.yml`, `device: name`).
void ReadOptics(
    const YamlNode& d, const std::string& rig_path, const std::string& default_device, PinholeCamera* k, Pose* pose) {
  if (auto c = d.Find("calibration")) {
    const std::string name = d.Get<std::string>("device", default_device);
    try {
      const DeviceCalibration cal = LoadDeviceCalibration(ResolveBeside(rig_path, c->AsString()), name);
      *k = cal.intrinsics;
      *pose = cal.workbench_from_device;
    } catch (const InputError& e) {
      c->Fail(std::string("cannot use this calibration: ") + e.what());
    }
    if (d.Has("look_at") || d.Has("workbench_from_device")) *pose = DevicePose(d);  // an override
    return;
  }
  k->width = d["width"].AsInt();
  k->height = d["height"].AsInt();
  k->fx = d["fx"].AsDouble();
  k->fy = d["fy"].AsDouble();
  k->cx = d["cx"].AsDouble();
  k->cy = d["cy"].AsDouble();
  k->skew = d.Get<double>("skew", 0.0);
  if (auto dist = d.Find("distortion")) {
    const auto v = dist->AsDoubles(5);
    k->distortion = {v[0], v[1], v[2], v[3], v[4]};
  }
  const std::string problem = k->Problem();
  if (!problem.empty()) d.Fail(problem);
  *pose = DevicePose(d);
}

double Positive(const YamlNode& n, const std::string& key, double fallback) {
  auto v = n.Find(key);
  if (!v) return fallback;
  const double x = v->AsDouble();
  if (!(x > 0)) v->Fail("must be positive");
  return x;
}

double NonNegative(const YamlNode& n, const std::string& key, double fallback) {
  auto v = n.Find(key);
  if (!v) return fallback;
  const double x = v->AsDouble();
  if (x < 0) v->Fail("must not be negative");
  return x;
}

void ReadProjector(const YamlNode& p, const std::string& path, ProjectorDevice* projector) {
  p.CheckKeys({"driver",
               "monitor",
               "calibration",
               "device",
               "width",
               "height",
               "fx",
               "fy",
               "cx",
               "cy",
               "skew",
               "distortion",
               "look_at",
               "workbench_from_device",
               "brightness",
               "gamma",
               "black_level",
               "focus_m",
               "aperture_m"});
  if (auto n = p.Find("driver")) projector->driver = n->AsChoice("projector driver", {"sim", "window"});
  projector->monitor = p.Get<int>("monitor", -1);
  ReadOptics(p, path, "projector", &projector->intrinsics, &projector->workbench_from_device);
  projector->brightness = Positive(p, "brightness", 1.0);
  projector->gamma = Positive(p, "gamma", 2.2);
  projector->black_level = NonNegative(p, "black_level", 0.0);
  if (projector->black_level >= 0.5) p["black_level"].Fail("a fraction of white, well under 1 (0.001 to 0.005)");
  projector->focus_m = NonNegative(p, "focus_m", 0.0);
  projector->aperture_m = NonNegative(p, "aperture_m", 0.0);
  if (projector->aperture_m > 0.1) p["aperture_m"].Fail("metres: a projector lens is a few millimetres across");
}

void ReadCamera(const YamlNode& c, const std::string& path, CameraDevice* camera) {
  c.CheckKeys({"driver",   "index", "calibration", "device",     "width",      "height",  "fx",
               "fy",       "cx",    "cy",          "skew",       "distortion", "look_at", "workbench_from_device",
               "exposure", "gain",  "gamma",       "shot_noise", "read_noise", "blur_px", "vignetting",
               "controls", "uri"});
  if (auto n = c.Find("driver")) camera->driver = n->AsChoice("camera driver", {"sim", "opencv"});
  camera->index = c.Get<int>("index", 0);
  camera->uri = c.Get<std::string>("uri", "");
  if (!camera->uri.empty() && camera->uri.find("://") == std::string::npos) {
    camera->uri = ResolveBeside(path, camera->uri);
  }
  if (auto controls = c.Find("controls")) {
    controls->CheckKeys(CameraControlNames());
    for (const std::string& key : controls->Keys()) {
      const YamlNode v = (*controls)[key];
      const bool boolean = key.rfind("auto", 0) == 0;
      camera->controls.emplace_back(key, boolean ? (v.AsBool() ? 1.0 : 0.0) : v.AsDouble());
    }
  }
  ReadOptics(c, path, "camera", &camera->intrinsics, &camera->workbench_from_device);
  camera->exposure = Positive(c, "exposure", 1.0);
  camera->gain = Positive(c, "gain", 1.0);
  camera->gamma = Positive(c, "gamma", 2.2);
  camera->shot_noise = NonNegative(c, "shot_noise", 0.01);
  camera->read_noise = NonNegative(c, "read_noise", 0.003);
  camera->blur_px = NonNegative(c, "blur_px", 0.5);
  camera->vignetting = NonNegative(c, "vignetting", 0.0);
  if (camera->vignetting >= 1) c["vignetting"].Fail("a fraction of the light, from 0 to under 1");
}

void ReadDepth(const YamlNode& d, const std::string& path, DepthDevice* depth) {
  d.CheckKeys({"driver",
               "uri",
               "calibration",
               "device",
               "width",
               "height",
               "fx",
               "fy",
               "cx",
               "cy",
               "skew",
               "distortion",
               "look_at",
               "workbench_from_device",
               "range_m",
               "fps",
               "axial_noise",
               "baseline_m",
               "disparity_step_px",
               "lateral_noise_px",
               "max_incidence_deg",
               "edge_gap_m",
               "profile",
               "correlation_px",
               "correlated_fraction",
               "warp_m_at_1m",
               "mixed_pixel_fraction",
               "ir_shadow",
               "emitter_in_device_m",
               "min_return",
               "specular_lobe_deg",
               "tof_noise_m",
               "multipath",
               "modulation_mhz",
               "wiggle_m"});
  if (auto n = d.Find("profile")) {
    depth->ApplyProfile(n->AsChoice("depth profile", {"ideal", "basic", "structured_light", "tof"}));
  }
  if (auto n = d.Find("driver")) depth->driver = n->AsChoice("depth driver", {"sim", "openni2", "replay"});
  depth->uri = d.Get<std::string>("uri", "");
  if (depth->driver == "replay") depth->uri = ResolveBeside(path, depth->uri);
  ReadOptics(d, path, "sensor", &depth->intrinsics, &depth->workbench_from_device);
  if (auto r = d.Find("range_m")) {
    const auto v = r->AsDoubles(2);
    if (!(v[0] > 0 && v[1] > v[0])) r->Fail("range must be [near, far] with 0 < near < far");
    depth->min_range_m = v[0];
    depth->max_range_m = v[1];
  }
  depth->fps = Positive(d, "fps", 30.0);
  if (auto a = d.Find("axial_noise")) {
    a->CheckKeys({"a_m", "b", "z0_m"});
    depth->axial_a_m = NonNegative(*a, "a_m", depth->axial_a_m);
    depth->axial_b = NonNegative(*a, "b", depth->axial_b);
    depth->axial_z0_m = NonNegative(*a, "z0_m", depth->axial_z0_m);
  }
  depth->baseline_m = Positive(d, "baseline_m", depth->baseline_m);
  depth->disparity_step_px = NonNegative(d, "disparity_step_px", depth->disparity_step_px);
  depth->lateral_noise_px = NonNegative(d, "lateral_noise_px", depth->lateral_noise_px);
  depth->max_incidence_deg = Positive(d, "max_incidence_deg", depth->max_incidence_deg);
  depth->edge_gap_m = Positive(d, "edge_gap_m", depth->edge_gap_m);
  if (auto n = d.Find("correlation_px")) {
    depth->correlation_px = n->AsInt();
    if (depth->correlation_px < 0 || depth->correlation_px > 31) n->Fail("0 (off) to 31 pixels");
  }
  if (auto n = d.Find("correlated_fraction")) {
    depth->correlated_fraction = n->AsDouble();
    if (!(depth->correlated_fraction >= 0 && depth->correlated_fraction <= 1)) n->Fail("0 to 1");
  }
  depth->warp_m_at_1m = NonNegative(d, "warp_m_at_1m", depth->warp_m_at_1m);
  if (auto n = d.Find("mixed_pixel_fraction")) {
    depth->mixed_pixel_fraction = n->AsDouble();
    if (!(depth->mixed_pixel_fraction >= 0 && depth->mixed_pixel_fraction <= 1)) n->Fail("0 to 1");
  }
  depth->ir_shadow = d.Get<bool>("ir_shadow", depth->ir_shadow);
  if (auto n = d.Find("emitter_in_device_m")) depth->emitter_in_device_m = n->AsVector3();
  depth->min_return = NonNegative(d, "min_return", depth->min_return);
  if (auto n = d.Find("specular_lobe_deg")) {
    depth->specular_lobe_deg = n->AsDouble();
    if (!(depth->specular_lobe_deg >= 0 && depth->specular_lobe_deg < 90)) n->Fail("0 to 90 degrees");
  }
  depth->tof_noise_m = NonNegative(d, "tof_noise_m", depth->tof_noise_m);
  depth->multipath = NonNegative(d, "multipath", depth->multipath);
  depth->modulation_mhz = Positive(d, "modulation_mhz", depth->modulation_mhz);
  depth->wiggle_m = NonNegative(d, "wiggle_m", depth->wiggle_m);
}

void ReadTwin(const YamlNode& t, SimScene* scene) {
  t.CheckKeys({"mounting"});
  if (auto m = t.Find("mounting")) {
    m->CheckKeys({"translation_m", "rotation_deg", "focal_fraction", "principal_px", "depth_focal_fraction"});
    Mounting& o = scene->mounting;
    o.translation_m = NonNegative(*m, "translation_m", 0);
    o.rotation_deg = NonNegative(*m, "rotation_deg", 0);
    o.focal_fraction = NonNegative(*m, "focal_fraction", 0);
    o.principal_px = NonNegative(*m, "principal_px", 0);
    o.depth_focal_fraction = NonNegative(*m, "depth_focal_fraction", 0);
    if (o.focal_fraction >= 0.2 || o.depth_focal_fraction >= 0.2) m->Fail("focal tolerances must be under 0.2");
  }
}

// `calibration:` at the top: the devices' optics from a calibration file, or "auto".
void ReadCalibration(const YamlNode& c, const std::string& path, Rig* rig) {
  const std::string value = c.AsString();
  if (value == "auto") {
    if (rig->projector.driver != "sim" || rig->camera.driver != "sim" || rig->depth.driver != "sim")
      c.Fail("'auto' calibrates the simulated rig's twin; a real rig names the file `sar calibrate` wrote");
    rig->calibration = "auto";
    rig->calibrated = false;
    return;
  }
  rig->calibration = ResolveBeside(path, value);
  try {
    const CalibrationFile file = LoadCalibrationFile(rig->calibration);
    if (!file.Find("projector") || !file.Find("camera"))
      throw InputError({rig->calibration, 0, 0, ""}, "has no projector and camera (sar calibrate run writes them)");
    ApplyCalibration(file, rig);
  } catch (const InputError& e) {
    c.Fail(std::string("cannot use this calibration: ") + e.what());
  }
}

void ReadBench(const YamlNode& b, SimScene* scene) {
  b.CheckKeys({"size_m", "centre_m", "albedo"});
  if (auto centre = b.Find("centre_m")) {
    const auto v = centre->AsDoubles(2);
    scene->bench_centre_m = {v[0], v[1]};
  }
  if (auto sz = b.Find("size_m")) {
    const auto v = sz->AsDoubles(2);
    if (!(v[0] > 0 && v[1] > 0)) sz->Fail("bench size must be positive");
    scene->bench_size_m = {v[0], v[1]};
  }
  if (auto a = b.Find("albedo")) scene->bench_albedo = Albedo(*a);
}

void ReadChessboard(const YamlNode& cb, Chessboard* board_out) {
  cb.CheckKeys({"inner_corners", "square_m", "border_squares", "workbench_from_board"});
  Chessboard& board = *board_out;
  if (auto ic = cb.Find("inner_corners")) {
    const auto v = ic->AsDoubles(2);
    board.inner_cols = static_cast<int>(v[0]);
    board.inner_rows = static_cast<int>(v[1]);
    if (board.inner_cols < 2 || board.inner_rows < 2) ic->Fail("need at least 2 x 2 inner corners");
  }
  board.square_m = Positive(cb, "square_m", board.square_m);
  board.border_squares = cb.Get<int>("border_squares", board.border_squares);
  if (auto pose = cb.Find("workbench_from_board")) board.workbench_from_board = ParsePose(*pose);
}

void ReadParts(const YamlNode& parts, const std::string& path, SimScene* scene) {
  for (const YamlNode& pn : parts.Items()) {
    pn.CheckKeys({"name", "mesh", "scale", "albedo", "specular", "workbench_from_object", "in_bin"});
    SimPart part;
    part.name = pn.Get<std::string>("name", "part " + std::to_string(scene->parts.size()));
    part.mesh = ResolveBeside(path, pn["mesh"].AsString());
    if (!std::filesystem::exists(part.mesh)) pn["mesh"].Fail("mesh file not found: " + part.mesh);
    part.scale = Positive(pn, "scale", 1.0);
    if (auto a = pn.Find("albedo")) part.albedo = Albedo(*a);
    if (auto sp = pn.Find("specular")) {
      part.specular = sp->AsDouble();
      if (!(part.specular >= 0 && part.specular <= 1)) sp->Fail("specular must lie between 0 and 1");
    }
    if (auto pose = pn.Find("workbench_from_object")) part.workbench_from_object = ParsePose(*pose);
    if (auto b = pn.Find("in_bin")) {
      part.in_bin = b->AsString();
      const auto& bins = scene->bins;
      if (std::none_of(bins.begin(), bins.end(), [&](const SimBin& bin) { return bin.name == part.in_bin; }))
        b->Fail("no bin named '" + part.in_bin + "' in scene.bins");
    }
    for (const SimPart& other : scene->parts)
      if (other.name == part.name) pn["name"].Fail("a second part named '" + part.name + "'");
    scene->parts.push_back(part);
  }
}

void ReadBins(const YamlNode& bins, SimScene* scene) {
  for (const YamlNode& bn : bins.Items()) {
    bn.CheckKeys({"name", "workbench_from_bin", "size_mm", "wall_mm", "albedo"});
    SimBin bin;
    bin.name = bn["name"].AsString();
    for (const SimBin& other : scene->bins)
      if (other.name == bin.name) bn["name"].Fail("a second bin named '" + bin.name + "'");
    bin.workbench_from_bin = ParsePose(bn["workbench_from_bin"]);
    if (auto sz = bn.Find("size_mm")) {
      const auto v = sz->AsDoubles(3);
      bin.size_m = Eigen::Vector3d(v[0], v[1], v[2]) / 1000;
      if (!(bin.size_m.minCoeff() > 0)) sz->Fail("sizes must be positive");
    }
    if (auto w = bn.Find("wall_mm")) {
      bin.wall_m = w->AsDouble() / 1000;
      if (!(bin.wall_m > 0 && 2 * bin.wall_m < bin.size_m.head<2>().minCoeff() && bin.wall_m < bin.size_m.z()))
        w->Fail("the wall must be thinner than half the bin and lower than its walls");
    }
    if (auto a = bn.Find("albedo")) bin.albedo = Albedo(*a);
    scene->bins.push_back(bin);
  }
}

void ReadHand(const YamlNode& h, SimScene* scene) {
  h.CheckKeys({"finger_radius_m", "finger_length_m", "finger_tilt_deg", "keyframes"});
  scene->finger_tilt_deg = h.Get<double>("finger_tilt_deg", scene->finger_tilt_deg);
  if (!(scene->finger_tilt_deg >= 0 && scene->finger_tilt_deg <= 80)) h["finger_tilt_deg"].Fail("0 to 80 degrees");
  scene->finger_radius_m = Positive(h, "finger_radius_m", scene->finger_radius_m);
  scene->finger_length_m = Positive(h, "finger_length_m", scene->finger_length_m);
  for (const YamlNode& k : h["keyframes"].Items()) {
    k.CheckKeys({"t_s", "fingertip"});
    HandKeyframe kf{k["t_s"].AsDouble(), k["fingertip"].AsVector3()};
    if (!scene->hand.empty() && kf.t_s < scene->hand.back().t_s) k["t_s"].Fail("keyframes must be in time order");
    scene->hand.push_back(kf);
  }
}

}  // namespace

bool DepthDevice::ApplyProfile(const std::string& name) {
  const DepthDevice basic;
  // Every noise key back to the basic profile's value, then the profile's own.
  axial_a_m = basic.axial_a_m, axial_b = basic.axial_b, axial_z0_m = basic.axial_z0_m;
  disparity_step_px = basic.disparity_step_px, lateral_noise_px = basic.lateral_noise_px;
  max_incidence_deg = basic.max_incidence_deg, edge_gap_m = basic.edge_gap_m;
  correlation_px = 0, correlated_fraction = 0, warp_m_at_1m = 0, mixed_pixel_fraction = 0, ir_shadow = false;
  min_return = 0, specular_lobe_deg = basic.specular_lobe_deg;
  tof_noise_m = 0, multipath = 0, modulation_mhz = basic.modulation_mhz, wiggle_m = 0;
  if (name == "basic") {
  } else if (name == "ideal") {  // exact depth everywhere a surface faces the sensor: for debugging
    axial_a_m = axial_b = 0, disparity_step_px = 0, lateral_noise_px = 0;
    max_incidence_deg = 89.9, edge_gap_m = 1000;
  } else if (name == "structured_light") {  // Kinect v1 / Xtion (docs/rig.md, with the sources)
    correlation_px = 9;
    correlated_fraction = 0.6;
    warp_m_at_1m = 0.003;
    mixed_pixel_fraction = 0.3;
    ir_shadow = true;
    min_return = 0.02;
  } else if (name == "tof") {                        // Kinect v2 / Azure Kinect (docs/rig.md, with the sources)
    axial_a_m = axial_b = 0, disparity_step_px = 0;  // no disparity: the phase of modulated light
    tof_noise_m = 0.001;
    max_incidence_deg = 85;
    mixed_pixel_fraction = 0.8;  // flying pixels: most readings at a jump mix its two sides
    min_return = 0.02;
    multipath = 1.0;
    wiggle_m = 0.002;
  } else {
    return false;
  }
  profile = name;
  return true;
}

Rig LoadRig(const std::string& path_in) {
  const std::string path = path_in == "sim" ? DefaultRigPath() : path_in;
  const YamlNode root = YamlNode::LoadFile(path);
  // `touch`: the bench's touch settings, read by the session (session::RigTouchOptions); the rig
  // does not know their keys.
  root.CheckKeys({"version", "seed", "calibration", "projector", "camera", "depth", "touch", "twin", "scene"});
  root.CheckVersion(Rig::kVersion);
  Rig rig;
  rig.source = path;
  rig.seed = static_cast<uint64_t>(root.Get<int>("seed", 1));
  if (auto t = root.Find("touch")) rig.touch = std::make_shared<const YamlNode>(*t);
  ReadProjector(root["projector"], path, &rig.projector);
  ReadCamera(root["camera"], path, &rig.camera);
  ReadDepth(root["depth"], path, &rig.depth);
  rig.scene.design = {{rig.projector.intrinsics, rig.projector.workbench_from_device},
                      {rig.camera.intrinsics, rig.camera.workbench_from_device},
                      {rig.depth.intrinsics, rig.depth.workbench_from_device}};
  if (auto t = root.Find("twin")) ReadTwin(*t, &rig.scene);
  if (auto c = root.Find("calibration")) ReadCalibration(*c, path, &rig);
  if (auto s = root.Find("scene")) {
    s->CheckKeys({"ambient", "bench", "chessboard", "bins", "parts", "hand"});
    rig.scene.ambient = NonNegative(*s, "ambient", rig.scene.ambient);
    if (auto b = s->Find("bench")) ReadBench(*b, &rig.scene);
    if (auto cb = s->Find("chessboard")) {
      rig.scene.has_chessboard = true;
      ReadChessboard(*cb, &rig.scene.chessboard);
    }
    if (auto bins = s->Find("bins")) ReadBins(*bins, &rig.scene);  // before the parts that start in them
    if (auto parts = s->Find("parts")) ReadParts(*parts, path, &rig.scene);
    if (auto h = s->Find("hand")) ReadHand(*h, &rig.scene);
  }
  return rig;
}

}  // namespace sar::rig
