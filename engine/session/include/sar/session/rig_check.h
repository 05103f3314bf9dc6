#pragma once
// `sar rig check` (docs/real-bench.md): the bench check projected (lesson/bench_check.h: origin,
// axes, 10 mm grid, the depth sensor's view, rows of buttons) with live touch debugging. Each
// depth frame goes through the touch detector the teaching session uses, with the rig's touch
// settings; every button shows its points and state on the projector, and every change of state
// is printed, so an engineer at the bench sees where touch works and why it does not.

#include <functional>
#include <string>
#include <vector>

#include "sar/lesson/bench_check.h"
#include "sar/rig/rig.h"

namespace sar::session {

struct RigCheckOptions {
  std::vector<lesson::CheckButton> buttons;  ///< what can be pressed (BenchCheckButtonRows, LessonButtons)
  lesson::BenchCheckOptions picture;
  bool window = false;          ///< the projector image fullscreen on the rig's monitor
  bool simulated_clock = true;  ///< time = the sensor's frame time (headless sim runs)
  double render_fps = 10;       ///< projector frames per second of that time
  double max_s = 0;             ///< stop after this long (0: until a quit key, a stop request, or the sensor ends)
  /// projector.png and camera.png (the simulated rig's) once the bench is learnt, the same as
  /// the first press shows (_first_press), and touch.csv ("" = none)
  std::string out_dir;
  std::function<std::string()> stop_request;  ///< polled each frame: a reason ends the check
  rig::OperatorScript operator_script;        ///< the simulated rig's operator
  bool progress = true;                       ///< print the state changes and the summary
};

struct RigCheckReport {
  struct ButtonResult {
    std::string name;
    int presses = 0;
    int max_points = 0;
    std::vector<Eigen::Vector3d> press_centroids;  ///< workbench frame, one per press
  };
  std::vector<ButtonResult> buttons;
  int depth_frames = 0, projector_frames = 0;
  double duration_s = 0;
  std::string stopped_by;  ///< what ended it: "the end of the operator's script", "the quit key", ...
  bool failed = false;     ///< the depth sensor failed (stopped_by says how); the summary still holds
  std::string Summary() const;
};

/// Runs the check until max_s, a stop request, the quit key (Esc or Q on the window), the end of
/// a simulated operator's script (plus a second), or the end of the sensor's frames. InputError
/// for a rig it cannot use (not calibrated, a device that does not open).
RigCheckReport RunRigCheck(const rig::Rig& rig, const RigCheckOptions& options);

}  // namespace sar::session
