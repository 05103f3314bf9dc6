#pragma once
// Gray-code captures on disk: one folder per board pose (pose_00/, pose_01/, ...) holding the
// camera image of every pattern (pattern_00.png ... as 8-bit grey), and capture.yml with the
// projector resolution and the board. Calibration can be rerun offline from them.

#include <string>
#include <vector>

#include "sar/calib/calibrate.h"

namespace sar::calib {

struct CaptureInfo {
  static constexpr int kVersion = 1;
  int projector_width = 0, projector_height = 0;
  BoardSpec board;
  std::vector<std::string> poses;   ///< folder names, in capture order
  Pose workbench_from_first_board;  ///< where the first pose's board lay (identity: it defines the frame)
};

/// Writes the images of one pose into folder/pose_name/ (atomically, image by image).
void SavePoseCapture(const std::string& folder, const std::string& pose_name, const std::vector<Image>& images);
/// Writes folder/capture.yml.
void SaveCaptureInfo(const std::string& folder, const CaptureInfo& info);
CaptureInfo LoadCaptureInfo(const std::string& folder);
/// Loads and decodes every pose. InputError naming the file for a missing image, one of another
/// size, or a wrong count.
std::vector<BoardView> LoadAndDecode(const std::string& folder,
                                     const CaptureInfo& info,
                                     const DecodeOptions& options = {});

}  // namespace sar::calib
