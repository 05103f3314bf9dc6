#pragma once
// Projector-camera calibration from gray-code captures of a chessboard (Moreno and Taubin 2012):
// camera intrinsics from the board corners; each corner's projector coordinates from a local
// homography fitted to the decoded pixels around it; projector intrinsics like a camera's; then
// the projector's pose relative to the camera, refining both devices jointly (cv::stereoCalibrate).
// The first pose, with the board lying on the bench, defines the workbench frame: z up, origin at
// the corner of the inner-corner grid from which the grid lies at x >= 0, y >= 0 (x along the rows
// of `inner_cols` corners) and whose neighbouring square inside the grid is black.

#include <string>
#include <vector>

#include "sar/calib/graycode.h"
#include "sar/camera/calibration_file.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::calib {

struct BoardSpec {
  int inner_cols = 9, inner_rows = 6;  ///< inner corners
  double square_m = 0.03;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<BoardSpec>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// Finds the board's inner corners in a grey or colour image, in a canonical order: row by row,
/// starting at the corner whose square towards the next corner of both directions is black, so
/// the board frame (x along the columns, y along the rows, z = x cross y: up, out of the print)
/// is the same whichever way the board is seen. False if the board is not found.
bool FindBoardCorners(const Image& image, const BoardSpec& board, std::vector<Eigen::Vector2d>* corners);

struct ProjectorCalibrationOptions {
  BoardSpec board;
  int homography_half_window_px = 24;  ///< decoded camera pixels within this of a corner fit its homography
  int min_window_points = 120;         ///< fewer decoded pixels: the corner is skipped
  double ransac_threshold_px = 1.0;    ///< projector pixels
  bool estimate_k3 = false;            ///< the fifth distortion coefficient (usually not needed)
  double outlier_factor = 3.0;         ///< a view whose RMS exceeds this x the median is named an outlier
  /// Where the first pose's board (its printed face: origin corner, x along the columns, z up)
  /// lies in the workbench frame. Identity: the workbench frame is that board's.
  Pose workbench_from_first_board;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<ProjectorCalibrationOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// One board pose: the camera image under the all-white pattern and the decoded maps.
struct BoardView {
  std::string name;  ///< e.g. the capture folder
  Image white;
  DecodedMaps decoded;
};

struct ViewReport {
  std::string name;
  int corners = 0;  ///< corners used for the projector (of inner_cols x inner_rows)
  double camera_rms_px = 0, projector_rms_px = 0;
  bool outlier = false;
};

/// How a calibration ended. OpenCV's solvers stop at their iteration limit or tolerance without
/// saying which; what the user needs to know is whether the result can be trusted.
enum class CalibrationOutcome {
  kGood,          ///< every pose fits, the projector's RMS is at most kHighRmsPx
  kOutlierViews,  ///< some poses fit much worse than the median: recapture or drop them
  kHighError,     ///< the projector's RMS is over kHighRmsPx: focus, exposure or a bent board
};
const char* ToString(CalibrationOutcome outcome);

struct ProjectorCalibration {
  static constexpr double kHighRmsPx = 0.5;
  CalibrationOutcome outcome = CalibrationOutcome::kGood;
  std::string reason;                   ///< when not kGood, in words with what to do
  DeviceCalibration camera, projector;  ///< poses in the workbench frame (the first board pose)
  Pose projector_from_camera;
  double camera_rms_px = 0, projector_rms_px = 0, stereo_rms_px = 0;
  std::vector<ViewReport> views;
  /// A few lines for people: errors, outliers, and what to do about them.
  std::string Report() const;
};

struct CameraCalibrationResult {
  PinholeCamera intrinsics;
  double rms_px = 0;
  std::vector<double> view_rms_px;
};

/// A camera alone from photographs of the board (at least 3; 10 or more tilted views advised).
/// Throws InputError naming the image where the board is not found.
CameraCalibrationResult CalibrateCamera(const std::vector<Image>& images, const BoardSpec& board);

/// Calibrates. Throws InputError (with what to do) for too few poses, a board not found, or too
/// few decoded corners. `projector_width/height` are the projector's resolution.
ProjectorCalibration CalibrateProjectorCamera(const std::vector<BoardView>& views,
                                              int projector_width,
                                              int projector_height,
                                              const ProjectorCalibrationOptions& options = {});

}  // namespace sar::calib
