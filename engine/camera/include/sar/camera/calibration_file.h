#pragma once
// Calibration results: an OpenCV cv::FileStorage YAML file (readable with cv::FileStorage in any
// language OpenCV supports), one node per device:
//
//   %YAML:1.0
//   ---
//   version: 1
//   devices: [ projector, camera ]
//   projector:
//     image_width: 1280
//     image_height: 800
//     camera_matrix: !!opencv-matrix { rows: 3, cols: 3, dt: d, data: [...] }   # K, with skew
//     distortion_coefficients: !!opencv-matrix { rows: 1, cols: 5, dt: d, ... } # k1 k2 p1 p2 k3
//     workbench_from_device: !!opencv-matrix { rows: 4, cols: 4, dt: d, ... }   # metres
//     rms_reprojection_error_px: 0.21                                           # optional
//     depth_correction:                    # optional, depth sensors (sar/camera/depth_correction.h)
//       image_width: 640
//       image_height: 480
//       inverse_depth_offset_per_m: !!opencv-matrix { rows: 12, cols: 16, dt: d, ... } # 1/m
//
// A missing or malformed field is an InputError naming the file and the key.

#include <optional>
#include <string>
#include <vector>

#include "sar/camera/depth_correction.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"

namespace sar {

struct DeviceCalibration {
  std::string name;                                 ///< "projector", "camera", "sensor", ...
  PinholeCamera intrinsics;                         ///< OpenCV model, pixels
  Pose workbench_from_device;                       ///< device pose in the workbench frame, metres
  std::optional<double> rms_reprojection_error_px;  ///< from calibration, when known
  std::optional<DepthCorrection> depth_correction;  ///< a depth sensor's fixed error, when measured
};

struct CalibrationFile {
  static constexpr int kVersion = 1;
  std::vector<DeviceCalibration> devices;

  /// The device called `name`, or nullptr.
  const DeviceCalibration* Find(const std::string& name) const;
};

/// Reads a calibration file. Throws InputError (file, key) on anything missing or malformed.
CalibrationFile LoadCalibrationFile(const std::string& path);
/// The named device of a calibration file; an InputError naming the file if it is not there.
DeviceCalibration LoadDeviceCalibration(const std::string& path, const std::string& device);
/// Writes atomically (a reader never sees half a file).
void SaveCalibrationFile(const std::string& path, const CalibrationFile& file);

}  // namespace sar
