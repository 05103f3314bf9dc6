#pragma once
// Opens a rig's devices by their drivers (docs/rig.md): the one place that knows which drivers
// exist. Every command and the session runtime get their sources here, so a new driver is added
// once. Above `sim` (the twin behind the `sim` driver) and `sensing` (replay, OpenNI2, OpenCV);
// callers see only sensing's FrameSource and this header.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "sar/assets/image.h"
#include "sar/camera/calibration_file.h"
#include "sar/rig/rig.h"
#include "sar/sensing/frames.h"

namespace sar::gfx {
class Platform;
}  // namespace sar::gfx

namespace sar::devices {

/// The rig as the runtime knows it: rig::LoadRig, and for `calibration: auto` (a simulated rig)
/// the calibration of its twin, read from `cache_dir` ("" : DefaultCacheDir()) when this rig
/// was calibrated before, or made by CalibrateTwin (about a minute) and stored there first.
rig::Rig LoadCalibratedRig(const std::string& path, const std::string& cache_dir = "");
/// The same for a rig already read (and perhaps changed, as benchmarks change the depth profile).
rig::Rig Calibrated(rig::Rig rig, const std::string& cache_dir = "");

struct TwinCalibration {
  CalibrationFile file;  ///< camera, projector, and the depth sensor as "sensor"
  std::string report;    ///< the calibration's report, for people
};
/// The calibration an engineer makes on this simulated rig: gray-code patterns at the board
/// poses of rig::CalibrationBoardPoses (sar calibrate capture and run), then the depth sensor
/// registered to the first (sar calibrate depth). Uses only what the twin's devices see.
/// InputError when the rig has no chessboard or the calibration is not good.
TwinCalibration CalibrateTwin(const rig::Rig& rig);
/// `sar calibrate depth` on the twin: the board lying where the first calibration pose had it,
/// its corners in the sensor's IR image give the sensor's pose (calib::RegisterDepthSensor), then
/// 30 frames of the bench give its fixed depth error (calib::FitDepthCorrection). The file holds
/// the one device "sensor"; the report says how well depth and IR agree and what the correction
/// removed.
TwinCalibration RegisterTwinDepthSensor(const rig::Rig& rig);
/// `sar calibrate depth` on any depth source with an infrared stream (a live OpenNI2 sensor, a
/// replay of one, the twin): the board lies where the first calibration pose had it
/// (`workbench_from_first_board`: its printed face in the workbench frame). Reads one infrared
/// frame (the board's corners give the pose), then 32 depth frames: the first checks the pose
/// against the board's plane, 30 give the fixed depth error, the last checks again, corrected.
/// The source must give raw frames (no depth correction). InputError when it has no infrared
/// stream, ends early, or the board is not found.
/// `between` runs after the infrared frame and before the depth frames: a live sensor's IR
/// projector, covered for the infrared image, must be uncovered for depth.
TwinCalibration RegisterDepthSensor(FrameSource& source,
                                    const rig::Chessboard& board,
                                    const Pose& workbench_from_first_board,
                                    const std::function<void()>& between = {});
/// The twin's sensor as RegisterTwinDepthSensor reads it, as a FrameSource: what `sar calibrate
/// depth --record` writes into a replay folder. One infrared frame, then the 32 depth frames.
std::unique_ptr<FrameSource> OpenTwinRegistrationSource(const rig::Rig& rig);

/// Where LoadCalibratedRig keeps `rig`'s twin calibration: named by everything that changes it.
std::string TwinCalibrationPath(const rig::Rig& rig, const std::string& cache_dir = "");

struct DepthSourceOptions {
  rig::OperatorScript script;   ///< simulated rig: what the scripted operator does on the bench
  bool pace_real_time = false;  ///< simulated rig: each frame waits for its time on the wall clock
  uint64_t first_frame = 0;     ///< simulated rig: index of the first frame (a reopened source goes on)
};

/// The rig's depth sensor: `sim` (the twin, frames at the sensor's rate in sensor time; it owns
/// its GL context, so create it on the thread that reads it), `replay` (the recording folder in
/// `uri`) or `openni2` (the live sensor in `uri`, "" = the first). InputError naming the rig file
/// and key when the driver is unknown or the device cannot be opened. With a measured depth
/// correction in the rig's calibration, every frame comes corrected (CorrectDepth).
std::unique_ptr<FrameSource> OpenDepthSource(const rig::Rig& rig, const DepthSourceOptions& options = {});
/// A frame read from the sensor, corrected for its fixed error as calibration measured it (the
/// second form: by the rig's, when it has one). Programs that read the twin's sensor directly
/// (sim::Simulator::RenderDepth) call this, as OpenDepthSource does.
void CorrectDepth(const DepthCorrection& correction, DepthFrame* frame);
void CorrectDepth(const rig::Rig& rig, DepthFrame* frame);

/// The rig's projector output on a real bench (`projector.driver: window`): a fullscreen window
/// on `projector.monitor` (numbered from 0, as `sar rig init` lists them; -1: a window of the
/// projector's size). InputError naming the rig file and key when the monitor does not exist, or
/// when its mode is not the projector's width x height: patterns drawn at another size would be
/// stretched onto it, and every decoded pixel would be wrong.
std::unique_ptr<gfx::Platform> OpenProjectorWindow(const rig::Rig& rig, const std::string& title);

/// The rig's colour camera: `sim` (the twin with the projector dark; owns its GL context) or
/// `opencv` (VideoCapture `index`, with the rig's `camera.controls` set; what the device refused
/// is appended to `refused`, naming the rig file and control). InputError as for OpenDepthSource.
std::unique_ptr<FrameSource> OpenCameraSource(const rig::Rig& rig, std::vector<std::string>* refused = nullptr);

/// What the bench camera sees while the projector shows an image: how a session records the
/// bench as a person there sees it.
class BenchCamera {
 public:
  virtual ~BenchCamera() = default;
  /// The camera's image at time t while the projector shows `projector_image` (projector size).
  virtual Image Capture(const Image& projector_image, double t_s, uint64_t frame_index) = 0;
};

/// The twin's camera on a simulated rig, drawing with `platform` (current on the calling thread);
/// nullptr for a real camera, which does not see a rendered image but the bench itself.
std::unique_ptr<BenchCamera> OpenBenchCamera(const rig::Rig& rig,
                                             gfx::Platform& platform,
                                             const rig::OperatorScript& script);

}  // namespace sar::devices
