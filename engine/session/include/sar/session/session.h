#pragma once
// The teaching session (docs/teaching.md): which step the operator is at, what the buttons do,
// the video's play state, and the append-only session log it resumes from after a crash.
//
// Threads: TeachingSession is driven by one thread (the one that processes sensor frames) and
// read by another (the renderer, through Snapshot); every public member takes the lock.

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "sar/core/pose.h"
#include "sar/lesson/compose.h"
#include "sar/lesson/lesson.h"
#include "sar/media/video.h"
#include "sar/touch/touch.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::session {

/// One event of the session log: a JSON object with at least "event", "t" (session time, s) and
/// "utc" (the wall clock when it was written).
struct LogEvent {
  std::string event;
  double t = 0;
  std::string json;  ///< the whole line
};

/// An append-only JSON-lines file, one event per line, written with O_APPEND and flushed to the
/// disk (fdatasync) after each line, so a crash loses at most the event being written. A torn last
/// line (a kill in the middle of a write) is cut off when the file is opened again.
/// ISO 8601 in UTC with milliseconds: "2026-12-17T23:50:01.250Z" (every log event's "utc").
std::string UtcTimestamp(std::chrono::system_clock::time_point when);

class SessionLog {
 public:
  /// Opens (creating) the file and reads the events already in it. InputError if it cannot.
  explicit SessionLog(const std::string& path);
  ~SessionLog();
  SessionLog(const SessionLog&) = delete;
  SessionLog& operator=(const SessionLog&) = delete;

  const std::string& path() const { return path_; }
  /// The events read when opening (in order), and whether a torn line was cut off.
  const std::vector<LogEvent>& previous() const { return previous_; }
  bool repaired() const { return repaired_; }
  /// Appends {"event": event, "t": t, ...fields}; `fields_json` is a JSON object (or "{}").
  void Append(const std::string& event, double t, const std::string& fields_json = "{}");
  /// Every event since the last fresh session_start (including those read when opening).
  std::vector<LogEvent> CurrentSession() const;

 private:
  std::string path_;
  int fd_ = -1;
  std::vector<LogEvent> previous_, appended_;
  bool repaired_ = false;
  mutable std::mutex mutex_;
};

/// Where to resume from a log: the step last entered in a session that did not end, or -1.
int ResumeStep(const lesson::Lesson& lesson, const std::vector<LogEvent>& events);
/// The serial of the unit a session builds: its first session_start's "serial" ("" if none).
/// Give it SessionLog::CurrentSession(), so a resumed unit keeps the serial it started with.
std::string UnitSerial(const std::vector<LogEvent>& session);
/// The units a log holds: its fresh (not resumed) session_starts.
int CountUnits(const std::vector<LogEvent>& events);

struct StepTime {
  std::string id;
  int visits = 0;
  double total_s = 0;
};
/// Time spent per step (in lesson order) from a session's step_left events.
std::vector<StepTime> CycleTimes(const lesson::Lesson& lesson, const std::vector<LogEvent>& events);

struct SessionOptions {
  touch::TouchOptions touch;
  double sensor_timeout_s = 0.5;  ///< no depth frame for this long: "sensor lost"
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<SessionOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// What is being built, and by whom: the session_start event keeps them (with the lesson's
/// revision and content hash), so a report can say which unit took how long.
struct UnitInfo {
  std::string serial;         ///< the unit's serial number ("" = none given)
  std::string operator_name;  ///< who built it ("" = not said)
};

/// What the sensors showed of the current step's evidence (docs/verification.md): one check.
struct EvidenceVerdict {
  bool satisfied = false;
  bool paused = false;  ///< a hand hides the place: no verdict either way
  /// placed | wrong_pose | wrong_part | missing | obstructed | unknown | picked | waiting
  std::string kind;
  std::string message;  ///< the leading problem in the operator's words ("" when satisfied)
  std::string part;     ///< the part the evidence is about
  std::string seen;     ///< the part found there
  std::string bin;      ///< a bin to light (where the right part is)
  /// What is wrong, to draw on the bench: wrong_part | turned | offset | not_seated | missing |
  /// unknown ("" when nothing is, or the place cannot be seen).
  std::string problem;
  double turn_deg = 0;  ///< turned: about the vertical, from where it is to where it goes
  /// Satisfied: the time of the oldest reading that shows it (the pooled frames' first); the
  /// settle time counts from then. 0: as of the check.
  double held_since_s = 0;
  double error_mm = 0, error_deg = 0, confidence = 0;
  Pose workbench_from_seen;
  Pose workbench_from_target;  ///< where the part goes
  std::string json;            ///< every reading, for the log
};

class TeachingSession {
 public:
  /// Starts (or resumes) at `start_step`; writes session_start and step_entered to the log.
  TeachingSession(const lesson::Lesson& lesson,
                  SessionLog* log,
                  SessionOptions options,
                  int start_step,
                  double now,
                  const std::string& description,
                  const UnitInfo& unit = {});

  /// Touch regions for the buttons of the current step (re-read after every step change).
  std::vector<touch::Region> Regions() const;
  /// Bumped whenever the step changes (the touch regions must be replaced).
  int step_generation() const;
  /// Button presses and seeks from the touch detector, with its per-region feedback.
  void OnTouch(const std::vector<touch::TouchEvent>& events,
               const std::map<std::string, touch::RegionReport>& reports,
               double now);
  /// The tracker's latest word on a lesson part: its pose when valid; otherwise content placed
  /// relative to the part is hidden and the status line says why.
  void OnTracking(const std::string& part,
                  bool valid,
                  const Pose& workbench_from_part,
                  const std::string& state,
                  const std::string& reason,
                  double now);
  /// A check of the current step's evidence. Once it has held for the step's settle time the
  /// step is confirmed ("verified" in the log, step_left how: verified); returns true then.
  /// Every change of what is seen is logged ("verification"); its message is on the status line.
  bool OnEvidence(const EvidenceVerdict& verdict, double now);
  /// The hand entered a bin's zone during a step that ends on evidence: logged (`pick`), for the
  /// cycle time's pick part.
  void OnPick(const std::string& bin, double now);
  /// A depth frame arrived at `now` (the sensor is alive).
  void OnDepthFrame(double now);
  /// The background model is being learnt: the status line asks to keep hands off.
  void SetLearning(bool learning);
  /// Something failed (a runtime thread caught an exception): the status line says `message` for
  /// a few seconds of session time, ahead of everything else.
  void SetFault(const std::string& message, double now);
  /// Timers: step timers, the sensor timeout, the video reaching its out point.
  void Tick(double now);
  /// What the projector shows now.
  lesson::StepState Snapshot(double now) const;

  int step() const;
  /// The tracked parts' poses (what Snapshot's part_poses has), without the rest of a snapshot.
  std::map<std::string, Pose> TrackedPoses() const;
  bool finished() const;
  bool sensor_lost() const;  ///< no depth frame for longer than sensor_timeout_s
  /// Steps entered so far, in order (ids).
  std::vector<std::string> visited() const;

 private:
  void Enter(int step, double now, const std::string& how);
  void Leave(double now, const std::string& how);
  void Press(const std::string& button, double now);
  void Finish(double now);
  static std::string Fields(std::initializer_list<std::pair<const char*, std::string>> quoted,
                            std::initializer_list<std::pair<const char*, double>> numbers = {});

  const lesson::Lesson& lesson_;
  SessionLog* log_;
  SessionOptions options_;
  mutable std::mutex mutex_;
  int step_ = 0;
  int generation_ = 0;
  double entered_at_ = 0;
  bool finished_ = false;
  bool learning_ = false;
  std::optional<double> last_depth_s_;
  bool sensor_lost_ = false;
  std::optional<media::Playback> video_;
  double video_duration_s_ = 0;
  std::map<std::string, double> progress_, fired_at_, seek_finger_;
  std::map<std::string, Pose> tracked_;           ///< parts with a valid pose
  std::map<std::string, std::string> untracked_;  ///< parts without one: the tracker's state
  bool tracking_ = false;                         ///< a tracker reports on the parts
  std::vector<std::string> visited_;
  std::string fault_;
  double fault_at_ = 0;
  // The current step's evidence.
  std::optional<double> satisfied_since_;
  std::string evidence_message_, evidence_seen_;  ///< the verdict shown (logged when it changes)
  std::string evidence_last_;                     ///< the last check's, shown or not
  int satisfied_checks_ = 0;                      ///< satisfied verdicts in a row
  std::vector<lesson::BenchProblem> problems_;    ///< the last verdict's, drawn on the bench
  double evidence_checks_ = 0;
};

}  // namespace sar::session
