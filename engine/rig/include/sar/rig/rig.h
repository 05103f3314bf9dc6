#pragma once
// The rig file (rig.yaml, docs/rig.md): the devices over the workbench and, for a simulated rig,
// the scene they see. A real rig uses the same file with real drivers named for the devices.
// Descriptions only: `devices` opens a rig's sources, `sim` is the twin that renders a simulated one.

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sar/camera/calibration_file.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"

namespace sar {
class YamlNode;
}  // namespace sar

namespace sar::rig {

struct ProjectorDevice {
  std::string driver = "sim";  ///< sim | window (a real projector: fullscreen on `monitor`)
  int monitor = -1;
  PinholeCamera intrinsics;
  Pose workbench_from_device;
  double brightness = 1.0;  ///< irradiance of a white pixel at 1 m, normal incidence (ambient = same units)
  double gamma = 2.2;       ///< projector response: linear light = (value / 255) ^ gamma
  // The twin's optics (docs/rig.md, "The projector's and the camera's light"):
  double black_level = 0;  ///< light of a black pixel, fraction of white (contrast 1000:1 is 0.001)
  double focus_m = 0;      ///< distance along the axis at which it is sharp (0: sharp everywhere)
  double aperture_m = 0;   ///< lens aperture diameter: blur circle = fx aperture |1/focus - 1/z| px
};

struct CameraDevice {
  std::string driver = "sim";  ///< sim | opencv (a real camera: cv::VideoCapture index `index`)
  int index = 0;
  /// opencv only, instead of `index`: a video file, an image sequence ("frames/%06d.png") or a
  /// stream ("rtsp://..."), as cv::VideoCapture opens it; a path is resolved beside the rig file.
  std::string uri;
  PinholeCamera intrinsics;
  Pose workbench_from_device;
  /// A real camera's controls, set through its driver in the order written (`controls:`; names
  /// in CameraControlNames, values in the driver's units, e.g. V4L2's exposure in 100 us).
  std::vector<std::pair<std::string, double>> controls;
  double exposure = 1.0;  ///< simulated: linear scale from irradiance x albedo to full scale
  double gain = 1.0;
  double gamma = 2.2;         ///< encoding: value = linear ^ (1 / gamma)
  double shot_noise = 0.01;   ///< shot-noise standard deviation at full scale (scales with sqrt(signal))
  double read_noise = 0.003;  ///< read-noise standard deviation, fraction of full scale
  double blur_px = 0.5;       ///< Gaussian defocus blur, sigma in pixels (0: none)
  double vignetting = 0;      ///< light lost in the image corners, falling off as the radius squared
};

/// The camera controls a rig's `camera.controls` may set: auto_exposure, exposure, gain,
/// autofocus, focus, auto_white_balance, white_balance (booleans as 0 / 1).
const std::vector<std::string>& CameraControlNames();

struct DepthDevice {
  std::string driver = "sim";  ///< sim | openni2 | replay
  std::string uri;             ///< openni2: device URI ("" = first); replay: recording folder
  PinholeCamera intrinsics;
  Pose workbench_from_device;
  double min_range_m = 0.4, max_range_m = 4.0;
  double fps = 30.0;
  // Kinect/Xtion-like noise (docs/rig.md; Nguyen, Izadi, Lovell 2012; Khoshelham, Elberink 2012).
  double axial_a_m = 0.0012, axial_b = 0.0019, axial_z0_m = 0.4;  ///< sigma(z) = a + b (z - z0)^2
  double baseline_m = 0.075;         ///< emitter-camera baseline, for disparity quantisation
  double disparity_step_px = 0.125;  ///< 1/8 px sub-pixel disparity
  double lateral_noise_px = 0.5;     ///< sigma of the lateral position error, pixels
  double max_incidence_deg = 78.0;   ///< surfaces seen more obliquely give no reading
  double edge_gap_m = 0.02;          ///< depth jumps larger than this (at 1 m, scaled by z^2) give no reading
  // Structured-light realism (docs/rig.md, "Depth sensor profiles"); all off in the basic profile.
  std::string profile = "basic";    ///< ideal | basic | structured_light | tof: the defaults of the keys here
  int correlation_px = 0;           ///< noise correlated over this window (the matcher's; Kinect v1: 9)
  double correlated_fraction = 0;   ///<   this share of the noise variance (the rest per pixel)
  double warp_m_at_1m = 0;          ///< RMS of the device's fixed low-frequency depth error at 1 m (~ z^2)
  double mixed_pixel_fraction = 0;  ///< readings at a depth jump that mix both sides (the rest: none)
  bool ir_shadow = false;           ///< no reading where the emitter cannot light the surface
  Eigen::Vector3d emitter_in_device_m{0.075, 0, 0};  ///< the IR emitter in the sensor frame
  /// No reading where the surface returns too little of the sensor's light: its IR albedo (the
  /// mean of its albedo, less its specular share) x cos(incidence) x (1 m / distance)^2 below
  /// this (dark surfaces; 0: off).
  double min_return = 0;
  double specular_lobe_deg = 10;  ///< a specular part's surface within this of facing the sensor saturates it
  // Time of flight (Kinect v2 / Azure Kinect class; docs/rig.md); all off in the other profiles.
  double tof_noise_m = 0;      ///< sigma of a reading with return 1; sigma = this / sqrt(return)
  double multipath = 0;        ///< light arriving by one bounce off nearby surfaces, x the physical amount (0: off)
  double modulation_mhz = 80;  ///< modulation frequency: the phase of the multipath light, the wiggling's period
  double wiggle_m = 0;         ///< amplitude of the periodic distance error ("wiggling"), period c / (8 f)
  /// The sensor's fixed depth error as calibration measured it (`sar calibrate depth`): belief,
  /// applied to every frame the runtime reads (devices::OpenDepthSource); the twin never reads it.
  std::optional<DepthCorrection> correction;
  /// Sets every noise key to `name`'s defaults (InputError-free: false for an unknown name).
  bool ApplyProfile(const std::string& name);

  double AxialSigma(double z_m) const { return axial_a_m + axial_b * (z_m - axial_z0_m) * (z_m - axial_z0_m); }
};

struct Chessboard {
  static constexpr double kThicknessM = 0.0003;  ///< printed on paper: its top lies this far above what it rests on
  int inner_cols = 9, inner_rows = 6;            ///< inner corners
  double square_m = 0.03;
  int border_squares = 1;     ///< white margin around the squares, in squares
  Pose workbench_from_board;  ///< board frame: origin at the first inner corner, x along cols, z up
};

struct SimPart {
  std::string name;
  std::string mesh;  ///< path (resolved against the rig file)
  double scale = 1.0;
  Eigen::Vector3d albedo = {0.6, 0.6, 0.6};
  /// Where it stands when the session starts. With `in_bin`, its rotation is how the part lies in
  /// the bin and its translation an offset along the bin's floor: the twin stands the part's
  /// lowest point on the floor, the middle of its footprint at the offset.
  Pose workbench_from_object;
  double specular = 0;  ///< share of the light reflected as by a mirror (polished metal: 0.5-0.9)
  std::string in_bin;   ///< the bin it starts in ("" = none: workbench_from_object as it is)
};

/// A tray on the bench that parts start in: a floor and four walls, open at the top.
struct SimBin {
  std::string name;
  Pose workbench_from_bin;                      ///< its footprint's centre, on the bench; z up
  Eigen::Vector3d size_m = {0.14, 0.10, 0.04};  ///< outside: width (x), depth (y), wall height
  double wall_m = 0.004;                        ///< the walls' and the floor's thickness
  Eigen::Vector3d albedo = {0.15, 0.30, 0.60};  ///< blue plastic
};

/// A device's optics: intrinsics and pose in the workbench frame.
struct DeviceModel {
  PinholeCamera intrinsics;
  Pose workbench_from_device;
};

/// The devices as the rig file draws them. For a simulated rig they are the twin's design:
/// its true devices differ from them by the mounting tolerances (sim::TwinTruth).
struct TwinDesign {
  DeviceModel projector, camera, depth;
};

/// How far a simulated rig's true devices lie from the rig file's values: uniform in +- each
/// value, drawn from the rig's seed (docs/rig.md, "Truth and belief"). All zero: the twin is
/// built exactly as drawn.
struct Mounting {
  double translation_m = 0;         ///< each axis of each device's position
  double rotation_deg = 0;          ///< each axis of each device's orientation
  double focal_fraction = 0;        ///< the projector's and camera's focal lengths (calibration finds them)
  double principal_px = 0;          ///< the projector's and camera's principal points, pixels
  double depth_focal_fraction = 0;  ///< the depth sensor's true focal length against its factory intrinsics
  bool Any() const {
    return translation_m > 0 || rotation_deg > 0 || focal_fraction > 0 || principal_px > 0 || depth_focal_fraction > 0;
  }
};

struct HandKeyframe {
  double t_s = 0;
  Eigen::Vector3d fingertip = {0, 0, 0.3};  ///< workbench frame, metres
};

/// The operator's hand takes a part from where it lies and sets it down at `to`. The twin plays
/// it (sim::Simulator::Play): from where the hand is at `start_s` to the part's top, grip; the
/// part lifted `lift_m`, carried above `to` and turned on the way, lowered onto it, let go; the
/// hand back up and on to where its path has it at the end. The hand's own keyframes do not
/// count while a carry lasts; carries do not overlap.
struct Carry {
  std::string part;  ///< the twin's part (by name)
  double start_s = 0;
  double reach_s = 0.9;    ///< to the part's top
  double lift_s = 0.4;     ///< up by lift_m
  double move_s = 1.2;     ///< above `to`
  double place_s = 0.6;    ///< down onto it
  double retreat_s = 0.5;  ///< the hand back to its own path
  double lift_m = 0.10;
  Pose to;  ///< workbench_from_object where it ends
  /// true: `to` is where the part was before its last carry (back into the bin it came from);
  /// the twin fills it in.
  bool back = false;
  double GripS() const { return start_s + reach_s; }
  double ReleaseS() const { return GripS() + lift_s + move_s + place_s; }
  double EndS() const { return ReleaseS() + retreat_s; }
};

/// What a scripted operator does in the twin, handed to a simulated rig's sources (devices::
/// OpenDepthSource). The only way the runtime and the scripted operator act on the simulated
/// bench; a real rig ignores it.
struct OperatorScript {
  std::vector<HandKeyframe> hand;  ///< the fingertip's path (empty: no hand in view)
  std::vector<Carry> carries;      ///< parts moved, in time order
};

/// The simulated bench: what the twin renders. Nothing outside the twin (`sim`, `devices`, the
/// apps and tests) reads it: the runtime knows the bench through calibration and its sensors.
struct SimScene {
  TwinDesign design;  ///< the devices as drawn; the twin's truth is this moved by `mounting`
  Mounting mounting;
  double ambient = 0.15;  ///< ambient irradiance (projector brightness units)
  Eigen::Vector2d bench_size_m = {1.2, 0.8};
  Eigen::Vector2d bench_centre_m = {0.0, 0.0};  ///< centre of the bench top (x, y) in the workbench frame
  Eigen::Vector3d bench_albedo = {0.55, 0.55, 0.52};
  bool has_chessboard = false;
  Chessboard chessboard;
  std::vector<SimPart> parts;
  std::vector<SimBin> bins;
  double finger_radius_m = 0.009, finger_length_m = 0.09;
  double finger_tilt_deg = 45;     ///< from vertical, towards the operator (-y): a pointing finger
  std::vector<HandKeyframe> hand;  ///< empty: no hand in view

  /// The fingertip at time t (linear between keyframes, held before the first and after the last).
  bool FingertipAt(double t_s, Eigen::Vector3d* fingertip) const;
};

struct Rig {
  static constexpr int kVersion = 1;
  std::string source;
  uint64_t seed = 1;
  /// The bench's `touch:` section as written (session::RigTouchOptions reads it: the rig does not
  /// know the touch detector's keys). nullptr: none, the defaults.
  std::shared_ptr<const YamlNode> touch;
  /// The devices as the runtime knows them: drivers, settings, and the optics from `calibration`
  /// (or, without one, from the rig file).
  ProjectorDevice projector;
  CameraDevice camera;
  DepthDevice depth;
  /// Where the optics come from: "" the rig file's own values; a calibration file (`sar
  /// calibrate`); "auto" a simulated rig calibrated on its twin on first use and cached
  /// (devices::LoadCalibratedRig).
  std::string calibration;
  bool calibrated = true;  ///< false while an "auto" calibration has not been applied
  SimScene scene;
};

/// Sets the optics of the devices `file` has (projector, camera, and the depth sensor under
/// "sensor") and marks the rig calibrated. Devices the file lacks keep their values.
void ApplyCalibration(const CalibrationFile& file, Rig* rig);

/// The optics the rig believes, as a calibration file (projector, camera, and "sensor"): what a
/// recording keeps beside its frames so that a replay believes what the recording session did.
CalibrationFile CalibrationOf(const Rig& rig);

/// The rig believed exactly as drawn: no mounting tolerances, no calibration, the twin's design
/// as the devices' optics. For tests and tools that place devices by hand.
Rig AsDrawn(Rig rig);

/// Board poses (workbench_from_board) that constrain a projector-camera calibration of the rig
/// well: the first lies flat on the bench at `centre`, the others are tilted up to 40 degrees
/// towards the devices (at -y) at heights up to 0.25 m. A calibration's workbench frame is the
/// first board's, moved by where that board lies on the bench (ProjectorCalibrationOptions::
/// workbench_from_first_board): the twin states the first pose, so its frame is the twin's.
std::vector<Pose> CalibrationBoardPoses(const Chessboard& board, const Eigen::Vector3d& centre = {0.0, 0.25, 0.0});
/// Where the printed face of the first calibration board lies in the workbench frame (the first
/// of CalibrationBoardPoses, raised by the paper's thickness): what an engineer who lays the
/// board against the bench's stops knows, and what sets the calibrated frame to the twin's.
Pose WorkbenchFromFirstBoard(const Chessboard& board);

/// The rig with nothing on the bench but the chessboard (no parts, no hand): for calibration.
Rig WithOnlyTheBoard(Rig rig);

/// Reads a rig file. `path` "sim" means the embedded default rig (content/sim/rig.yaml).
/// Every problem is an InputError naming the file, line and key.
Rig LoadRig(const std::string& path);
/// Where `--rig sim` points.
std::string DefaultRigPath();

}  // namespace sar::rig
