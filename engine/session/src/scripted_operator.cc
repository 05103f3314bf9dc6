#include "sar/session/scripted_operator.h"

#include <set>

#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar::session {

using lesson::ButtonAction;

namespace {

// Where the hand rests between presses: off to the right, above the bench.
const Eigen::Vector3d kAway(0.35, -0.25, 0.30);

// From away to above `xy`, down onto the bench, held `hold` seconds, and back (time `t` goes on).
void TouchAt(const Eigen::Vector2d& xy, double hold, const OperatorOptions& o, double* t, rig::OperatorScript* script) {
  const Eigen::Vector3d above(xy.x(), xy.y(), 0.08), on(xy.x(), xy.y(), 0.003);
  script->hand.push_back({* t += o.approach_s, above});
  script->hand.push_back({* t += o.descend_s, on});
  script->hand.push_back({* t += hold, on});
  script->hand.push_back({* t += o.descend_s, above});
  script->hand.push_back({* t += o.approach_s, kAway});
  *t += 0.1;
}

// The parts a step's evidence asks for at a pose (all of an `all`, the first of an `any`), with
// where the lesson says each goes on the bench.
void PartsToPlace(const lesson::Lesson& lesson,
                  const lesson::Evidence& e,
                  std::vector<std::pair<std::string, Pose>>* out) {
  switch (e.kind) {
    case lesson::Evidence::Kind::kPart: {
      const lesson::Part* parent = lesson.FindPart(e.relative_to);
      SAR_CHECK_MSG(parent, "no part " << e.relative_to);
      out->emplace_back(e.part, parent->workbench_from_part * e.parent_from_part);
      break;
    }
    case lesson::Evidence::Kind::kAll:
      for (const lesson::Evidence& x : e.of) PartsToPlace(lesson, x, out);
      break;
    case lesson::Evidence::Kind::kAny:
      if (!e.of.empty()) PartsToPlace(lesson, e.of.front(), out);
      break;
    default:
      break;
  }
}

// A plan whose hand waits away until `o.start_s`; returns the time the first move starts.
double BeginAway(const OperatorOptions& o, OperatorPlan* plan) {
  plan->script.hand.push_back({0.0, kAway});
  plan->script.hand.push_back({o.start_s, kAway});
  return o.start_s;
}

// Ends the plan at `t`, the hand away for a second more.
void EndAway(double t, OperatorPlan* plan) {
  plan->end_s = t;
  plan->script.hand.push_back({t + 1.0, kAway});
}

}  // namespace

const OptionTable<OperatorOptions>& OperatorOptions::Table() {
  using O = OperatorOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("start_s", &O::start_s, Range::AtLeast(0))
                                          .Add("read_s", &O::read_s, Range::AtLeast(0))
                                          .Add("approach_s", &O::approach_s, Range::Above(0))
                                          .Add("descend_s", &O::descend_s, Range::Above(0))
                                          .Add("hold_extra_s", &O::hold_extra_s, Range::AtLeast(0))
                                          .Add("try_video", &O::try_video)
                                          .Add("take_jumps", &O::take_jumps)
                                          .Add("verify_wait_s", &O::verify_wait_s, Range::AtLeast(0))
                                          .Add("evidence_judged", &O::evidence_judged);
  return table;
}
bool OperatorOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void OperatorOptions::Check() const { Table().Check(*this); }

OperatorPlan PlanOperator(const lesson::Lesson& lesson,
                          int start_step,
                          const touch::TouchOptions& touch,
                          const OperatorOptions& o) {
  OperatorPlan plan;
  double t = BeginAway(o, &plan);
  auto touch_at = [&](const Eigen::Vector2d& xy, double hold) { TouchAt(xy, hold, o, &t, &plan.script); };
  auto dwell = [&](const lesson::Button& b) {
    return b.action == ButtonAction::kPlayPause ? touch.dwell_play_pause_s : touch.dwell_s;
  };
  auto press = [&](const std::string& name) {
    const lesson::Button* b = lesson.FindButton(name);
    SAR_CHECK_MSG(b, "no button " << name);
    touch_at(b->placement.workbench_from_panel.translation().head<2>(), dwell(*b) + o.hold_extra_s);
    plan.expected.push_back("button:" + name);
  };
  auto shown = [&](const lesson::Step& s, ButtonAction action) -> const lesson::Button* {
    for (const std::string& n : s.buttons) {
      const lesson::Button* b = lesson.FindButton(n);
      if (b && b->action == action) return b;
    }
    return nullptr;
  };

  bool tried_video = !o.try_video;
  std::set<std::string> jumped, placed;
  int step = start_step;
  plan.expected.push_back("step_entered:" + lesson.steps[step].id);
  for (int guard = 0; guard < 4 * static_cast<int>(lesson.steps.size()) + 4; ++guard) {
    const lesson::Step& s = lesson.steps[step];
    t += o.read_s;
    const lesson::Button* play = shown(s, ButtonAction::kPlayPause);
    const lesson::Button* seek = shown(s, ButtonAction::kSeek);
    if (!tried_video && s.video && play && seek) {
      tried_video = true;
      const bool autoplay = s.video->autoplay;
      press(play->name);
      plan.expected.push_back(autoplay ? "video:pause" : "video:play");
      // Seek: onto the strip at 25 % of its length, held past the dwell.
      const Pose& p = seek->placement.workbench_from_panel;
      const bool along_x = seek->placement.size_mm.x() >= seek->placement.size_mm.y();
      const Eigen::Vector3d offset = along_x ? Eigen::Vector3d(-0.25 * seek->placement.size_mm.x() / 1000, 0, 0)
                                             : Eigen::Vector3d(0, -0.25 * seek->placement.size_mm.y() / 1000, 0);
      touch_at((p * offset).head<2>(), touch.dwell_s + 0.3);
      plan.expected.push_back("video:seek");
      press(play->name);
      plan.expected.push_back(autoplay ? "video:play" : "video:pause");
    }
    // A jump, once.
    std::string jump_button;
    if (o.take_jumps) {
      for (const auto& [button, target] : s.jumps) {
        if (!jumped.count(s.id + "/" + button)) {
          jump_button = button;
          jumped.insert(s.id + "/" + button);
          break;
        }
      }
    }
    int target;
    std::string how;
    if (!jump_button.empty()) {
      press(jump_button);
      target = lesson.StepIndex(s.jumps.at(jump_button));
    } else if (s.confirm.kind == lesson::Confirmation::Kind::kTimer) {
      t += s.confirm.timer_s;
      target = !s.next.empty() ? lesson.StepIndex(s.next) : step + 1;
    } else if (s.confirm.kind == lesson::Confirmation::Kind::kEvidence) {
      // The operator takes each part the step asks for and puts it where the lesson says (the
      // twin's part of the same name, from where it lies), and waits for the session to see it.
      std::vector<std::pair<std::string, Pose>> places;
      PartsToPlace(lesson, s.confirm.evidence, &places);
      for (const auto& [part, to] : places) {
        if (!placed.insert(part).second) continue;  // already where it goes (a step visited again)
        rig::Carry c;
        c.part = part;
        c.start_s = t;
        c.to = to;
        plan.script.carries.push_back(c);
        plan.script.hand.push_back({c.EndS(), kAway});  // the hand's own path resumes away
        t = c.EndS() + 0.1;
      }
      if (o.evidence_judged) {
        t += o.verify_wait_s;
      } else {
        t += o.read_s;
        press(s.confirm.button);
      }
      target = !s.next.empty() ? lesson.StepIndex(s.next) : step + 1;
    } else {
      press(s.confirm.button);
      target = !s.next.empty() ? lesson.StepIndex(s.next) : step + 1;
    }
    plan.expected.push_back("step_left:" + s.id);
    if (target >= static_cast<int>(lesson.steps.size())) {
      plan.expected.push_back("session_end");
      break;
    }
    step = target;
    plan.expected.push_back("step_entered:" + lesson.steps[step].id);
  }
  EndAway(t, &plan);
  return plan;
}

OperatorPlan PlanPresses(const std::vector<std::pair<std::string, Eigen::Vector2d>>& buttons,
                         const touch::TouchOptions& touch,
                         const OperatorOptions& o) {
  OperatorPlan plan;
  double t = BeginAway(o, &plan);
  for (const auto& [name, xy] : buttons) {
    t += o.read_s;
    TouchAt(xy, touch.dwell_s + o.hold_extra_s, o, &t, &plan.script);
    plan.expected.push_back("button:" + name);
  }
  EndAway(t, &plan);
  return plan;
}

}  // namespace sar::session
