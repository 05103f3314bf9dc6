#pragma once
// Registration of the depth sensor to the workbench: the board lying on the bench (where the
// first calibration pose put it, which defines the workbench frame) seen by the sensor's IR
// camera gives the sensor's pose. The board's plane in the sensor's own depth is a check: where
// depth and IR disagree (a depth bias, wrong intrinsics), the report says by how much. Measured
// on the simulated rig, correcting the IR pose with the plane made it worse (4.7 mm, 0.23 degrees
// instead of 1.1 mm, 0.05): a small, noisy, quantised patch fixes a plane less well than 54
// sub-pixel corners do. No hand-tuned offsets.

#include "sar/calib/calibrate.h"
#include "sar/camera/depth_correction.h"
#include "sar/sensing/frames.h"

namespace sar::calib {

struct DepthRegistration {
  Pose workbench_from_sensor;  ///< from the board's corners in the IR image
  int plane_points = 0;        ///< depth readings on the board
  double plane_rms_mm = 0;     ///< their distance to their own plane (the sensor's noise)
  double plane_angle_deg = 0;  ///< angle between that plane and the bench as the IR pose sees it
  double plane_offset_mm = 0;  ///< mean height of the readings above the bench, in the IR pose's frame
  /// True when depth and IR agree (within 0.5 degrees and 3 mm).
  bool Consistent() const { return plane_angle_deg < 0.5 && std::abs(plane_offset_mm) < 3.0; }
};

/// `ir` and `depth` come from the same sensor, with the board lying on the bench. Throws
/// InputError if the board is not found in the IR image or too few depth readings fall on it.
DepthRegistration RegisterDepthSensor(const Image& ir, const DepthFrame& depth, const BoardSpec& board);

/// The depth sensor's fixed error over its image, measured on the empty bench once the sensor's
/// pose is known (docs/calibration.md, "The depth sensor"). Each reading on the bench is compared
/// with where the pose says the bench is; the differences of inverse depth, averaged over the
/// frames (the temporal noise averages out, the fixed error does not), are fitted by a smooth grid
/// (least squares, second differences as the smoothness term, so the grid runs on smoothly where
/// nothing lies on the bench). Readings off the bench (the floor beyond its edge, anything left on
/// it) fall outside the gate and then outside 4 sigma of the first fit.
struct DepthCorrectionOptions {
  int cols = 16, rows = 12;  ///< grid nodes (the error's periods are an image width or longer)
  double smoothness = 1.0;   ///< weight of the second differences, per node, against the data's
  double gate_m = 0.03;      ///< first pass: readings further than this from the bench are not on it
  int step_px = 2;           ///< every step-th pixel along both axes
};
struct DepthCorrectionFit {
  DepthCorrection correction;
  int pixels = 0;             ///< pixels on the bench that the fit used
  double image_fraction = 0;  ///< of the pixels sampled
  double before_rms_mm = 0;   ///< the bench's depth error at those pixels (mean over the frames), RMS
  double after_rms_mm = 0;    ///< the same after correction
  double after_max_mm = 0;    ///< its largest
};
/// `frames` of the empty bench (the board may lie on it); `bench_from_sensor`: the sensor's pose in
/// a frame whose z = 0 plane is the bench's top. Throws InputError when too little of the image
/// sees the bench to fit the grid.
DepthCorrectionFit FitDepthCorrection(const std::vector<DepthFrame>& frames,
                                      const Pose& bench_from_sensor,
                                      const DepthCorrectionOptions& options = {});

}  // namespace sar::calib
