// The simulated rig's calibration, made on its twin as an engineer makes it on a real bench
// (docs/rig.md, "Truth and belief"): the runtime then believes this file, never the twin.

#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "sar/calib/calibrate.h"
#include "sar/calib/graycode.h"
#include "sar/calib/register_depth.h"
#include "sar/core/error.h"
#include "sar/core/hash.h"
#include "sar/core/paths.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"

namespace sar::devices {
namespace {

// Bump when the twin or the procedure changes what a calibration of the same rig comes out as.
constexpr const char* kProcedure = "twin-calibration 4";

void Put(std::ostream& o, const PinholeCamera& k) {
  o << k.width << ' ' << k.height << ' ' << k.fx << ' ' << k.fy << ' ' << k.cx << ' ' << k.cy << ' ' << k.skew << ' '
    << k.distortion.k1 << ' ' << k.distortion.k2 << ' ' << k.distortion.p1 << ' ' << k.distortion.p2 << ' '
    << k.distortion.k3 << '\n';
}
void Put(std::ostream& o, const Pose& p) { o << p.Matrix().format(Eigen::IOFormat(17)) << '\n'; }

// Everything that changes what the twin's devices see of the board: the design, the tolerances,
// the seed, the board, the devices' imaging settings.
uint64_t Fingerprint(const rig::Rig& rig) {
  std::ostringstream o;
  o << std::setprecision(17) << kProcedure << '\n' << rig.seed << '\n';
  const rig::TwinDesign& d = rig.scene.design;
  for (const rig::DeviceModel* m : {&d.projector, &d.camera, &d.depth}) {
    Put(o, m->intrinsics);
    Put(o, m->workbench_from_device);
  }
  const rig::Mounting& m = rig.scene.mounting;
  o << m.translation_m << ' ' << m.rotation_deg << ' ' << m.focal_fraction << ' ' << m.principal_px << ' '
    << m.depth_focal_fraction << '\n';
  const rig::Chessboard& b = rig.scene.chessboard;
  o << b.inner_cols << ' ' << b.inner_rows << ' ' << b.square_m << ' ' << b.border_squares << '\n';
  const rig::CameraDevice& c = rig.camera;
  o << c.gain << ' ' << c.gamma << ' ' << c.shot_noise << ' ' << c.read_noise << ' ' << c.blur_px << ' ' << c.vignetting
    << '\n';
  const rig::ProjectorDevice& p = rig.projector;
  o << p.brightness << ' ' << p.gamma << ' ' << p.black_level << ' ' << p.focus_m << ' ' << p.aperture_m << ' '
    << rig.scene.ambient << '\n';
  const rig::DepthDevice& z = rig.depth;
  o << z.profile << ' ' << z.axial_a_m << ' ' << z.axial_b << ' ' << z.axial_z0_m << ' ' << z.baseline_m << ' '
    << z.disparity_step_px << ' ' << z.lateral_noise_px << ' ' << z.correlation_px << ' ' << z.correlated_fraction
    << ' ' << z.warp_m_at_1m << ' ' << z.mixed_pixel_fraction << ' ' << z.ir_shadow << ' ' << z.min_return << ' '
    << z.specular_lobe_deg << ' ' << z.tof_noise_m << ' ' << z.multipath << ' ' << z.modulation_mhz << ' ' << z.wiggle_m
    << '\n';
  o << rig.scene.bench_size_m.transpose() << ' ' << rig.scene.bench_centre_m.transpose() << ' '
    << rig.scene.bench_albedo.transpose() << '\n';
  return Fnv1a().Add(o.str()).value();
}

}  // namespace

std::string TwinCalibrationPath(const rig::Rig& rig, const std::string& cache_dir) {
  char name[64];
  std::snprintf(name, sizeof name, "twin_calibration_%016llx.yml", static_cast<unsigned long long>(Fingerprint(rig)));
  return (cache_dir.empty() ? DefaultCacheDir() : cache_dir) + "/" + name;
}

TwinCalibration CalibrateTwin(const rig::Rig& rig_in) {
  if (!rig_in.scene.has_chessboard)
    throw InputError({rig_in.source, 0, 0, "scene.chessboard"},
                     "the simulated rig needs a chessboard to calibrate with");
  rig::Rig rig = rig::WithOnlyTheBoard(rig_in);
  rig.camera.exposure = 1.0;  // set for calibration: the white pattern below saturation
  auto platform = gfx::CreatePlatform();
  sim::Simulator sim(rig, *platform);
  const rig::Chessboard& b = rig.scene.chessboard;
  const calib::BoardSpec board{b.inner_cols, b.inner_rows, b.square_m};
  const PinholeCamera& pk = rig.projector.intrinsics;  // its size: what the rig drives it at
  const calib::GrayCodePatterns patterns = calib::GrayCodePatterns::For(pk.width, pk.height);
  const std::vector<Image> all = patterns.All();
  const std::vector<Pose> poses = rig::CalibrationBoardPoses(b);
  std::vector<calib::BoardView> views;
  for (size_t i = 0; i < poses.size(); ++i) {
    sim.SetChessboardPose(poses[i]);
    const std::vector<Image> captures = sim.RenderCameraSequence(all, 0.0, 1000 * i);
    views.push_back({"pose_" + ZeroPadded(i, 2), captures[0], calib::DecodeGrayCode(patterns, captures)});
  }
  calib::ProjectorCalibrationOptions o;
  o.board = board;
  o.workbench_from_first_board = rig::WorkbenchFromFirstBoard(b);  // laid against the bench's stops
  const calib::ProjectorCalibration c = calib::CalibrateProjectorCamera(views, pk.width, pk.height, o);
  if (c.outcome != calib::CalibrationOutcome::kGood)
    throw InputError({rig.source, 0, 0, "scene.chessboard"},
                     "the twin's calibration is not good: " + c.reason + "\n" + c.Report());
  const TwinCalibration depth = RegisterTwinDepthSensor(rig);
  TwinCalibration out;
  out.file.devices = {c.camera, c.projector, depth.file.devices.at(0)};
  out.report = c.Report() + depth.report;
  return out;
}

namespace {

// The twin with nothing but the board, lying where the first calibration pose had it, seen by
// the depth sensor: one infrared frame, then depth frames 0, 1..30 (a second at 30 Hz) and 100.
class TwinRegistrationSource final : public FrameSource {
 public:
  explicit TwinRegistrationSource(const rig::Rig& rig_in)
      : rig_(rig::WithOnlyTheBoard(rig_in)), platform_(gfx::CreatePlatform()), sim_(rig_, *platform_) {
    if (!rig_in.scene.has_chessboard)
      throw InputError({rig_in.source, 0, 0, "scene.chessboard"},
                       "the simulated rig needs a chessboard to register the depth sensor with");
    sim_.SetChessboardPose(rig::CalibrationBoardPoses(rig_.scene.chessboard)[0]);
  }
  std::string Describe() const override { return "the twin's depth sensor over the calibration board"; }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return false; }
  bool HasInfrared() const override { return true; }
  std::optional<ColorFrame> NextColor() override { return std::nullopt; }
  std::optional<ColorFrame> NextInfrared() override {
    if (ir_read_) return std::nullopt;
    ir_read_ = true;
    ColorFrame f;
    f.intrinsics = rig_.depth.intrinsics;
    f.image = sim_.RenderDepthInfrared(0.0, 0);
    return f;
  }
  std::optional<DepthFrame> NextDepth() override {
    if (depth_read_ > 31) return std::nullopt;
    const int i = depth_read_++;
    if (i == 0) return sim_.RenderDepth(0.0, 0);
    if (i == 31) return sim_.RenderDepth(0.0, 100);
    return sim_.RenderDepth((i - 1) / 30.0, static_cast<uint64_t>(i));
  }

 private:
  rig::Rig rig_;
  std::unique_ptr<gfx::Platform> platform_;
  sim::Simulator sim_;
  bool ir_read_ = false;
  int depth_read_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> OpenTwinRegistrationSource(const rig::Rig& rig) {
  return std::make_unique<TwinRegistrationSource>(rig);
}

TwinCalibration RegisterTwinDepthSensor(const rig::Rig& rig) {
  TwinRegistrationSource source(rig);
  return RegisterDepthSensor(source, rig.scene.chessboard, rig::WorkbenchFromFirstBoard(rig.scene.chessboard));
}

TwinCalibration RegisterDepthSensor(FrameSource& source,
                                    const rig::Chessboard& b,
                                    const Pose& workbench_from_first_board,
                                    const std::function<void()>& between) {
  const std::string what = source.Describe();
  if (!source.HasInfrared()) {
    throw InputError({"", 0, 0, "depth.driver"},
                     what +
                         " gives no infrared image, which registering the sensor needs (a replay recorded without "
                         "one, or a driver that does not read it)");
  }
  const calib::BoardSpec board{b.inner_cols, b.inner_rows, b.square_m};
  const std::optional<ColorFrame> ir_frame = source.NextInfrared();
  if (!ir_frame) throw InputError({"", 0, 0, "depth"}, what + " delivered no infrared frame");
  const Image& ir = ir_frame->image;
  if (between) between();
  auto next = [&](const char* purpose) {
    std::optional<DepthFrame> f = source.NextDepth();
    if (!f) throw InputError({"", 0, 0, "depth"}, what + " delivered no depth frame for " + purpose);
    return std::move(*f);
  };
  const DepthFrame first = next("the plane check");
  const calib::DepthRegistration uncorrected = calib::RegisterDepthSensor(ir, first, board);
  DeviceCalibration sensor;
  sensor.name = "sensor";
  sensor.intrinsics = first.intrinsics;  // the sensor's own (factory) intrinsics
  sensor.workbench_from_device = workbench_from_first_board * uncorrected.workbench_from_sensor;
  // A second of the bench, the board still on it (0.3 mm of paper), for the fixed depth error.
  std::vector<DepthFrame> frames;
  for (int i = 0; i < 30; ++i) frames.push_back(next("the depth correction"));
  const calib::DepthCorrectionFit fit = calib::FitDepthCorrection(frames, sensor.workbench_from_device);
  sensor.depth_correction = fit.correction;
  // The check again on a frame the fit did not see, corrected: the pose is the IR's either way.
  DepthFrame check = next("the check");
  CorrectDepth(fit.correction, &check);
  const calib::DepthRegistration reg = calib::RegisterDepthSensor(ir, check, board);
  TwinCalibration out;
  out.file.devices = {sensor};
  std::ostringstream r;
  const Eigen::Vector3d p = sensor.workbench_from_device.translation();
  r << "depth sensor at (" << p.x() << ", " << p.y() << ", " << p.z() << ") m in the workbench frame; depth plane "
    << (reg.Consistent() ? "agrees" : "DISAGREES") << " with the IR pose (" << reg.plane_angle_deg << " deg, "
    << reg.plane_offset_mm << " mm; " << reg.plane_points << " readings, noise " << reg.plane_rms_mm
    << " mm RMS; before the correction below " << uncorrected.plane_angle_deg << " deg, " << uncorrected.plane_offset_mm
    << " mm)\n"
    << "depth correction: the bench read " << fit.before_rms_mm << " mm RMS from where the IR pose puts it, "
    << fit.after_rms_mm << " mm after correction (max " << fit.after_max_mm << " mm; " << fit.pixels << " pixels, "
    << std::lround(100 * fit.image_fraction) << " % of the image, mean of " << frames.size() << " frames)\n";
  out.report = r.str();
  return out;
}

rig::Rig LoadCalibratedRig(const std::string& path, const std::string& cache_dir) {
  return Calibrated(rig::LoadRig(path), cache_dir);
}

rig::Rig Calibrated(rig::Rig rig, const std::string& cache_dir) {
  if (rig.calibration != "auto") return rig;
  const std::string file = TwinCalibrationPath(rig, cache_dir);
  if (!std::filesystem::exists(file)) {
    std::cerr << "calibrating the simulated rig on its twin (first use, about a minute; cached as " << file << ")\n";
    SaveCalibrationFile(file, CalibrateTwin(rig).file);  // atomically, creating the folder
  }
  try {
    rig::ApplyCalibration(LoadCalibrationFile(file), &rig);
  } catch (const InputError& e) {
    throw InputError({file, 0, 0, ""},
                     std::string("the cached twin calibration cannot be read (delete it): ") + e.what());
  }
  return rig;
}

}  // namespace sar::devices
