#pragma once
// Validation of a projector-camera calibration, as in the seed system but measured: find the
// board with the camera, render small squares onto its printed inner corners through the
// OpenGL projector model (the same path as every projected image), project them, find them in
// the camera image, and measure on the board how far each landed from its printed corner.

#include <functional>
#include <vector>

#include "sar/calib/calibrate.h"
#include "sar/gfx/platform.h"

namespace sar::calib {

struct ValidationReport {
  double rms_mm = 0, max_mm = 0;
  std::vector<Eigen::Vector2d> offsets_mm;  ///< per inner corner (row-major), on the board plane
  double board_distance_m = 0;              ///< camera to board centre
  Image heat_map;                           ///< the camera image with each corner's offset as a coloured disc
  Image projected;                          ///< the projector image that was shown
};

/// `capture` shows an image on the projector and returns the camera's image (fixed exposure).
/// Throws InputError when the board is not found or too few projected squares are seen.
ValidationReport ValidateCalibration(const DeviceCalibration& camera,
                                     const DeviceCalibration& projector,
                                     const BoardSpec& board,
                                     gfx::Platform& platform,
                                     const std::function<Image(const Image&)>& capture);

}  // namespace sar::calib
