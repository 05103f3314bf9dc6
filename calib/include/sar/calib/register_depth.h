#pragma once
// Registration of the depth sensor to the workbench: the board lying on the bench (where the
// first calibration pose put it, which defines the workbench frame) seen by the sensor's IR
// camera gives the sensor's pose. The board's plane in the sensor's own depth is a check: where
// depth and IR disagree (a depth bias, wrong intrinsics), the report says by how much. Measured
// on the simulated rig, correcting the IR pose with the plane made it worse (4.7 mm, 0.23 degrees
// instead of 1.1 mm, 0.05): a small, noisy, quantised patch fixes a plane less well than 54
// sub-pixel corners do. No hand-tuned offsets.

#include "sar/calib/calibrate.h"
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

}  // namespace sar::calib
