#pragma once
// What the projector shows to check a calibrated bench by eye (`sar rig check`, docs/real-bench.md):
// the workbench origin and axes, a 10 mm grid with every 100 mm numbered, the outline of what the
// depth sensor sees of the bench, and rows of buttons with their touch state. Everything is drawn
// in the workbench frame and reaches the projector through the same renderer as a lesson, so a
// grid line that lands off the ruler on the bench shows how far the rig's calibration is off
// there, and a button that never lights shows where touch does not work.

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "sar/core/pose.h"
#include "sar/scene/scene.h"
#include "sar/scene/scene_renderer.h"

namespace sar::lesson {

struct Lesson;

/// A button of the bench check, and what touch makes of it in the frame shown.
struct CheckButton {
  std::string name;
  Pose workbench_from_button;  ///< centre of the button on the bench, z up
  Eigen::Vector2d size_m = {0.03, 0.03};
  bool strip = false;  ///< a seek strip (touch reports where along it), not a button
  // Live, from the touch detector.
  std::string state = "idle";  ///< touch::ToString(RegionState): idle, entering, dwelling, fired, waiting_release
  int points = 0;              ///< depth points in its box
  double progress = 0;         ///< dwell 0..1
  bool covered = false;        ///< a palm or a part lies on it
  int presses = 0;             ///< presses so far
};

struct BenchCheckOptions {
  double grid_mm = 10;          ///< the fine grid; every 10th line is drawn brighter and numbered
  double axis_mm = 150;         ///< length of the x and y arrows
  double supersample = 1.5;     ///< picture pixels per projector pixel
  double max_extent_m = 1.5;    ///< the grid stops this far from the origin
  int max_texture_side = 4096;  ///< the bench picture's largest side (lowers its density if needed)
};

/// Two rows of test buttons where both the projector and the depth sensor reach the bench, at
/// its front (the operator's side, -y) and clear of the origin and the axes: five of 30 mm
/// ("a1".."a5") and, 50 mm behind them, five of 15 mm ("b1".."b5"), the smallest a lesson should
/// use. Fewer when the common area is narrow; none when there is no such area.
std::vector<CheckButton> BenchCheckButtonRows(const View& projector,
                                              const View& depth,
                                              const BenchCheckOptions& options = {});
/// The lesson's own buttons (all of them, whichever step shows them).
std::vector<CheckButton> LessonButtons(const Lesson& lesson);

class BenchCheckComposer {
 public:
  /// Draws the static picture now (grid, axes, numbers, the depth sensor's view when given).
  BenchCheckComposer(const View& projector, const View* depth, BenchCheckOptions options = {});
  ~BenchCheckComposer();

  /// The scene for one frame: the bench picture, every button with its touch state, and a
  /// status line ("" = none) near the front left of the projector's light.
  Scene Compose(const std::vector<CheckButton>& buttons, const std::string& status);
  /// The bench area the grid covers (workbench frame, x and y).
  Eigen::AlignedBox2d area() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar::lesson
