#pragma once
// The virtual operator of a simulated session: a fingertip path that follows a lesson the way a
// person would (read, press the step's button, try the video controls once, take each jump once),
// and the log events that path must produce. `sar teach --rig sim` and the session tests use it.
// It acts on the twin only through the script it hands to the rig's sources (rig::OperatorScript).

#include <string>
#include <utility>
#include <vector>

#include "sar/core/error.h"
#include "sar/lesson/lesson.h"
#include "sar/rig/rig.h"
#include "sar/touch/touch.h"

namespace sar::session {

struct OperatorPlan {
  rig::OperatorScript script;  ///< what the twin's operator does (devices::OpenDepthSource)
  std::vector<std::string>
      expected;      ///< "step_entered:ID", "button:NAME", "video:ACTION", "step_left:ID", "session_end"
  double end_s = 0;  ///< when the last press is done
};

struct OperatorOptions {
  double start_s = 1.5;        ///< first move (after the background has been learnt)
  double read_s = 0.8;         ///< looking at a step before acting
  double approach_s = 0.35;    ///< from away to above a button
  double descend_s = 0.15;     ///< from above the button onto it
  double hold_extra_s = 0.35;  ///< held this much longer than the dwell
  bool try_video = true;       ///< pause, seek to 25 %, play at the first step with a video
  bool take_jumps = true;      ///< press each step's jump buttons once (first visit)
  /// After putting a part in place, the time the session is given to see it before the operator
  /// goes on (a step that ends on evidence: the part at rest, the settle time, the check's rate).
  double verify_wait_s = 2.0;
  /// Whether the session judges evidence (it tracks parts). If not, the operator presses the
  /// step's next button after putting the part in place: the override.
  bool evidence_judged = true;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<OperatorOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// A mistake the scripted operator makes at a step that ends on evidence, and puts right once
/// it has been shown (a scenario file: `sar teach --mistakes FILE`, docs/verification.md,
/// "Planned mistakes"). The operator does not watch the projector: each mistake stays for
/// `notice_s`, then is put right the way the session asks.
struct Mistake {
  enum class Kind {
    kWrongPart,   ///< takes `part` instead and puts it where it goes; then back into its bin
    kTurned,      ///< sets the part down turned by `deg` about its vertical; then turns it
    kUpsideDown,  ///< sets it down upside down; then turns it over
    kOffset,      ///< `mm` off towards `towards_deg` (in the frame where it goes); then moves it
    kNotSeated,   ///< `mm` high; then presses it down
    kHandOver,    ///< leaves the hand over it for `notice_s` after setting it down
    kSkip,        ///< does not do the step: presses the next button (an override)
    kExtraPart,   ///< first takes `part` from its bin and leaves it on the bench at `at`; then the step
  } kind = Kind::kWrongPart;
  std::string step;  ///< the step's id
  std::string part;  ///< wrong part: the part taken instead
  double deg = 90, mm = 5, towards_deg = 0;
  Eigen::Vector2d at = {0.2, 0.1};  ///< extra part: where on the bench (workbench x, y; metres)
  double notice_s = 3.0;            ///< how long the mistake stays before it is put right
  SourceLocation where;
};
/// Reads a scenario file (`version: 1`, `mistakes: [...]`), checked against `lesson`: each step
/// must end on evidence about a part, a wrong part must be a lesson part with a mesh; an
/// InputError with file, line and key otherwise.
std::vector<Mistake> LoadMistakes(const std::string& path, const lesson::Lesson& lesson);

/// Plans the operator from `start_step` to the end of the lesson, making `mistakes`.
OperatorPlan PlanOperator(const lesson::Lesson& lesson,
                          int start_step,
                          const touch::TouchOptions& touch,
                          const OperatorOptions& options = {},
                          const std::vector<Mistake>& mistakes = {});

/// An operator who presses each button (name, centre on the bench) once, in order, each held
/// past the dwell: what `sar rig check` does on the simulated rig.
OperatorPlan PlanPresses(const std::vector<std::pair<std::string, Eigen::Vector2d>>& buttons,
                         const touch::TouchOptions& touch,
                         const OperatorOptions& options = {});

}  // namespace sar::session
