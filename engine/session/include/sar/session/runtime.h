#pragma once
// The session runtime behind `sar teach` (docs/teaching.md): three threads, four on the wall clock.
//   sensor thread:      depth frames from the rig's sensor (devices::OpenDepthSource)
//   processing thread:  touch detection -> TeachingSession (events, log); part tracking with the
//                       simulated clock
//   tracking thread:    part tracking on the newest frame (wall clock only)
//   render thread:      TeachingSession::Snapshot -> LessonComposer -> projector output
// Rendering never waits for the sensor: with a real clock the renderer draws at its own rate
// from the latest snapshot, and a sensor that stops delivering shows as a status line. With the
// simulated clock (headless runs on the simulated rig) time is the sensor's frame time, every
// frame is processed, and a projector frame is rendered every 1/render_fps of that time, so a run
// is reproducible whatever the machine's speed.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sar/assets/image.h"
#include "sar/core/pose.h"
#include "sar/core/stats.h"
#include "sar/lesson/lesson.h"
#include "sar/rig/rig.h"
#include "sar/sensing/frames.h"
#include "sar/session/outline_check.h"
#include "sar/session/scripted_operator.h"
#include "sar/session/session.h"

namespace sar::session {

/// A tracker's word on one part for one depth frame.
struct PartSighting {
  bool valid = false;  ///< a pose to use
  Pose workbench_from_part;
  std::string state;   ///< "searching", "tracking", ... (logged)
  std::string reason;  ///< why not valid
};

/// Follows one lesson part in the depth frames (the default is the tracking module's tracker).
class PartTracking {
 public:
  virtual ~PartTracking() = default;
  virtual PartSighting Update(const DepthFrame& frame) = 0;
};

struct RuntimeOptions {
  bool simulated_clock = true;  ///< time = sensor frame time (headless sim runs); false: the wall clock
  double render_fps = 10;       ///< projector frames per second (headless output and window)
  double camera_fps = 1;        ///< simulated rig only: camera views of the lit bench per second (0: none)
  std::string out_dir;          ///< headless output: projector.avi, camera.avi, step PNGs ("" = none)
  bool window = false;          ///< show the projector image fullscreen on the rig's monitor
  double max_s = 900;           ///< stop after this long (session time) even if not finished
  /// Polled while the session runs: a reason ("interrupted (SIGINT)") ends it cleanly, as the
  /// window's quit key (Esc or Q) does. The log marks it aborted and the next run resumes it.
  std::function<std::string()> stop_request;
  bool progress = true;  ///< print a line per step and the summary
  UnitInfo unit;         ///< the unit's serial and operator, for the log
  SessionOptions session;
  /// The in-session overlay check (outline_check.h): every `every_s` seconds, the camera measures
  /// how far each tracked part's projected outline lands from its edges, and the log keeps it.
  /// Needs the camera (the simulated rig's, with an output folder); 0: off.
  OutlineCheckOptions outline_check;
  /// Opens the depth source, on the sensor thread (a simulated sensor needs its own GL context
  /// there), again after a failure. Default: devices::OpenDepthSource for the rig, with the
  /// operator's script on a simulated rig.
  std::function<std::unique_ptr<FrameSource>()> make_source;
  rig::OperatorScript operator_script;  ///< the scripted operator's actions (simulated rig)
  bool track_parts = true;              ///< track the lesson's parts with the depth sensor (their content follows them)
  std::string model_cache_dir = "out/model_cache";  ///< prepared part models
  /// Makes the tracker of a lesson part. Default: tracking::PartTracker in a box around where the
  /// lesson says the part stands.
  std::function<std::unique_ptr<PartTracking>(const lesson::Part&)> make_tracker;
  /// Called on the render thread with every projector frame once it is drawn (t: session time).
  std::function<void(const Image& frame, const lesson::StepState& state, double t)> on_projector_frame;
  /// A depth source that throws is opened again this many times in a row before the session
  /// ends; each frame it delivers resets the count.
  int sensor_retries = 3;
  double sensor_retry_s = 1.0;  ///< wall clock: wait this long before opening it again
  /// Processing (touch, session) errors in a row after which the session ends.
  int processing_error_limit = 5;
  /// The numbers and the session's options (the functions and folders are not in the table).
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<RuntimeOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

using Stats = Summary;  ///< count, mean, median, p95, max (sar/core/stats.h)

struct RuntimeReport {
  bool finished = false;
  double session_s = 0;
  int projector_frames = 0, camera_frames = 0;
  std::vector<std::string> visited;
  Stats touch_ms;       ///< touch detection + session update per depth frame
  Stats tracking_ms;    ///< part tracking per depth frame (all parts)
  Stats render_ms;      ///< compose + render (+ read back) per projector frame
  Stats latency_ms;     ///< depth frame arrival -> the projector frame that reflects it is done
  int sensor_gaps = 0;  ///< times the sensor was reported lost
  bool simulated_clock = true;
  std::vector<std::string> statuses;  ///< every distinct status line the projector showed
  std::vector<StepTime> cycle_times;
  /// The outline checks, one per tracked part per check ("outline_check" in the log).
  struct OutlineCheckEntry {
    double t = 0;
    std::string part;
    OutlineReading reading;  ///< without its pixel lists
  };
  std::vector<OutlineCheckEntry> outline_checks;
  /// How each step that ends on evidence ended, in the order they did: from the log's
  /// verified and step_left events (how: verified, override, ...).
  struct StepVerification {
    std::string step;
    std::string how;                                     ///< verified | override | previous | jump | ...
    double step_s = 0;                                   ///< from entering the step to leaving it
    double error_mm = 0, error_deg = 0, confidence = 0;  ///< verified only
    /// The cycle time split (-1: not seen): pick, from entering the step to the hand in the
    /// part's bin; place, from then (or the step's start) to the part first found at its place,
    /// right or wrong; verify, from then to the step's end (corrections included).
    double pick_s = -1, place_s = -1, verify_s = -1;
    /// What the operator was shown was wrong, each kind once, in order (wrong_part, turned, offset,
    /// not_seated, unknown: the verification events' `problem`; a part not there yet is none).
    std::vector<std::string> problems;
  };
  std::vector<StepVerification> verifications;
  /// Errors caught in the runtime's threads ("thread: message"), recovered or not.
  std::vector<std::string> errors;
  /// Why the session ended early ("" when it finished or reached max_s): the thread that failed
  /// and what it said. The log is closed without session_end, so the next run resumes.
  std::string stopped_by;
  bool aborted = false;  ///< stopped_by is a request (the quit key, a signal), not a failure
  std::string Summary(const lesson::Lesson& lesson) const;
};

/// The touch settings of the bench: the rig file's `touch:` section (docs/teaching.md, "Touch"),
/// over the defaults. An InputError names the rig file's line and key of a bad one.
touch::TouchOptions RigTouchOptions(const rig::Rig& rig);

/// Runs a session to its end (or max_s). Throws InputError for a rig, part or output it cannot
/// use before the session starts; once it runs, an exception in any of its threads is caught,
/// logged (an "error" event) and shown on the status line. The sensor and tracking recover; a
/// failed renderer, or a sensor that cannot be reopened, ends the session cleanly (stopped_by).
RuntimeReport RunSession(
    const lesson::Lesson& lesson, const rig::Rig& rig, SessionLog& log, int start_step, const RuntimeOptions& options);

}  // namespace sar::session
