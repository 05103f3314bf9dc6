#pragma once
// Validation of a projector-camera calibration, as in the seed system but measured: find the
// board with the camera, render small squares onto the centres of its white squares through the
// OpenGL projector model (the same path as every projected image), project them, find them in
// the camera image, and measure on the board how far each landed from where it should.
// Over the whole work volume: the board laid at a grid of places at several heights
// (docs/calibration.md, "Validation over the work volume").

#include <functional>
#include <vector>

#include "sar/calib/calibrate.h"
#include "sar/core/stats.h"
#include "sar/gfx/platform.h"

namespace sar::calib {

/// One white square of the board, checked: a small square of light drawn onto its centre.
struct SquareCheck {
  Eigen::Vector2d board_m = Eigen::Vector2d::Zero();       ///< its centre in the board frame as found (below)
  Eigen::Vector3d workbench_m = Eigen::Vector3d::Zero();   ///< where the camera found it, calibrated workbench frame
  Eigen::Vector2d projector_px = Eigen::Vector2d::Zero();  ///< centroid of the square of light the projector drew
  Eigen::Vector2d offset_mm = Eigen::Vector2d::Zero();     ///< where the light landed minus the centre, board axes
};

struct ValidationReport {
  double rms_mm = 0, max_mm = 0;
  std::vector<SquareCheck> squares;  ///< per white square between the inner corners, row-major
  double board_distance_m = 0;       ///< camera to board centre
  double height_m = 0;               ///< the board's centre above the bench (calibrated workbench frame)
  /// The printed face as the camera found it: OpenCV's board frame, its origin at the first inner
  /// corner found, x along the columns found, z into the board (down, for a board lying face up).
  Pose workbench_from_board;
  Image heat_map;   ///< the camera image with each square's offset as a coloured disc
  Image projected;  ///< the projector image that was shown
};

/// `capture` shows an image on the projector and returns the camera's image (fixed exposure).
/// Throws InputError when the board is not found or too few projected squares are seen.
ValidationReport ValidateCalibration(const DeviceCalibration& camera,
                                     const DeviceCalibration& projector,
                                     const BoardSpec& board,
                                     gfx::Platform& platform,
                                     const std::function<Image(const Image&)>& capture);

/// Where to lay the board: flat, columns along +x, its printed face `height_m` above the bench
/// (on blocks), the centre of its inner corners at `centre_m`.
struct BoardPlacement {
  Eigen::Vector2d centre_m = Eigen::Vector2d::Zero();
  double height_m = 0;
};

/// A grid x grid of board places at each height, spread over the part of the bench where the
/// whole board (with a one-square white border) lies inside both the projector's and the
/// camera's image, as the calibration sees them. Throws InputError when the board fits nowhere
/// at some height.
std::vector<BoardPlacement> VolumePlan(const DeviceCalibration& camera,
                                       const DeviceCalibration& projector,
                                       const BoardSpec& board,
                                       const std::vector<double>& heights_m,
                                       int grid);

struct HeightFigures {
  double height_m = 0;           ///< the plan's height
  double measured_height_m = 0;  ///< the mean of the boards' heights as the camera found them
  int boards = 0;
  Summary error_mm;  ///< over every square of every board at this height
};

struct VolumeReport {
  std::vector<BoardPlacement> plan;
  std::vector<ValidationReport> boards;  ///< one per placement of the plan, in order
  std::vector<HeightFigures> heights;    ///< in the plan's order of heights
  Summary error_mm;                      ///< over every square
  /// One panel per height: the bench from above (x right, y up), each square a disc coloured
  /// green (0 mm) to red (`red_mm` or more) with its offset drawn 50 times larger.
  Image ErrorMaps(double red_mm = 1.0) const;
  std::string Text() const;  ///< the figures per height, for people
};

/// Validates at each placement of `plan`; `place(i)` asks for (or, on the twin, makes) placement i
/// and returns false to stop early (the report covers what was measured).
VolumeReport ValidateVolume(const DeviceCalibration& camera,
                            const DeviceCalibration& projector,
                            const BoardSpec& board,
                            const std::vector<BoardPlacement>& plan,
                            gfx::Platform& platform,
                            const std::function<bool(size_t)>& place,
                            const std::function<Image(const Image&)>& capture);

}  // namespace sar::calib
