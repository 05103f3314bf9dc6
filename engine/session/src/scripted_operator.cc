#include "sar/session/scripted_operator.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/core/options.h"
#include "sar/core/yaml.h"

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

std::vector<Mistake> LoadMistakes(const std::string& path, const lesson::Lesson& lesson) {
  const YamlNode root = YamlNode::LoadFile(path);
  root.CheckKeys({"version", "mistakes"});
  root.CheckVersion(1);
  std::vector<Mistake> out;
  using K = Mistake::Kind;
  static const std::vector<std::pair<std::string, K>> kKinds = {{"wrong_part", K::kWrongPart},
                                                                {"turned", K::kTurned},
                                                                {"upside_down", K::kUpsideDown},
                                                                {"offset", K::kOffset},
                                                                {"not_seated", K::kNotSeated},
                                                                {"hand_over", K::kHandOver},
                                                                {"extra_part", K::kExtraPart},
                                                                {"skip", K::kSkip}};
  std::vector<std::string> names;
  for (const auto& [n, k] : kKinds) names.push_back(n);
  for (const YamlNode& m : root["mistakes"].Items()) {
    m.CheckKeys({"step", "kind", "part", "deg", "mm", "towards_deg", "notice_s", "at"});
    Mistake x;
    x.where = m.Location();
    x.step = m["step"].AsString();
    const std::string kind = m["kind"].AsChoice("mistake", names);
    for (const auto& [n, k] : kKinds)
      if (n == kind) x.kind = k;
    const int step = lesson.StepIndex(x.step);
    if (step < 0) m["step"].Fail("no step '" + x.step + "' in " + lesson.source);
    const lesson::Step& s = lesson.steps[static_cast<size_t>(step)];
    std::vector<std::pair<std::string, Pose>> places;
    if (s.confirm.kind == lesson::Confirmation::Kind::kEvidence) PartsToPlace(lesson, s.confirm.evidence, &places);
    if (places.empty() && x.kind != K::kSkip)
      m["step"].Fail("step '" + x.step + "' does not end on a part at its place (confirm: {part: ...})");
    if (auto v = m.Find("notice_s")) x.notice_s = v->AsDouble();
    if (x.notice_s < 0 || x.notice_s > 60) m["notice_s"].Fail("notice_s must be 0 to 60 s");
    if (auto v = m.Find("deg")) x.deg = v->AsDouble();
    if (auto v = m.Find("mm")) x.mm = v->AsDouble();
    if (auto v = m.Find("towards_deg")) x.towards_deg = v->AsDouble();
    if ((x.kind == K::kOffset || x.kind == K::kNotSeated) && !(x.mm > 0 && x.mm <= 100))
      m["mm"].Fail("mm must be above 0 and at most 100");
    if (x.kind == K::kWrongPart || x.kind == K::kExtraPart) {
      x.part = m["part"].AsString();
      const lesson::Part* p = lesson.FindPart(x.part);
      if (!p || p->mesh.empty()) m["part"].Fail("no part '" + x.part + "' with a mesh in " + lesson.source);
      if (x.part == places.front().first) m["part"].Fail("the " + kind + " is the step's own part '" + x.part + "'");
    }
    if (auto v = m.Find("at")) {
      const std::vector<double> xy = v->AsDoubles(2);
      x.at = {xy[0], xy[1]};
    }
    if (std::any_of(out.begin(), out.end(), [&](const Mistake& o) { return o.step == x.step; }))
      m["step"].Fail("a second mistake at step '" + x.step + "' (one per step)");
    out.push_back(x);
  }
  return out;
}

OperatorPlan PlanOperator(const lesson::Lesson& lesson,
                          int start_step,
                          const touch::TouchOptions& touch,
                          const OperatorOptions& o,
                          const std::vector<Mistake>& mistakes) {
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
  std::set<std::string> jumped, placed, mistaken;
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
    auto carry = [&](const std::string& part, const Pose& to, bool back) {
      rig::Carry c;
      c.part = part;
      c.start_s = t;
      c.to = to;
      c.back = back;
      plan.script.carries.push_back(c);
      plan.script.hand.push_back({c.EndS(), kAway});  // the hand's own path resumes away
      t = c.EndS() + 0.1;
      return c;
    };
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
      // twin's part of the same name, from where it lies), and waits for the session to see it;
      // at the first visit, with the step's planned mistake first.
      std::vector<std::pair<std::string, Pose>> places;
      PartsToPlace(lesson, s.confirm.evidence, &places);
      const Mistake* mistake = nullptr;
      for (const Mistake& m : mistakes)
        if (m.step == s.id && !mistaken.count(s.id)) mistake = &m;
      if (mistake) mistaken.insert(s.id);
      const bool skip = mistake && mistake->kind == Mistake::Kind::kSkip;
      for (size_t k = 0; k < places.size() && !skip; ++k) {
        const auto& [part, to] = places[k];
        if (!placed.insert(part).second) continue;  // already where it goes (a step visited again)
        if (mistake && k == 0) {
          using K = Mistake::Kind;
          // Turns about the part's middle (its mesh's box, where it goes).
          const lesson::Part* p = lesson.FindPart(part);
          Eigen::Vector3d mid = Eigen::Vector3d::Zero();
          if (p && !p->mesh.empty()) mid = (LoadMesh(p->mesh).Bounds().center() * p->scale).cast<double>();
          const Pose to_mid(Eigen::Quaterniond::Identity(), mid), from_mid(Eigen::Quaterniond::Identity(), -mid);
          switch (mistake->kind) {
            case K::kWrongPart: {
              const lesson::Part* wrong = lesson.FindPart(mistake->part);
              carry(mistake->part, wrong->workbench_from_part, false);  // where it would go: the same place
              t += mistake->notice_s;
              carry(mistake->part, Pose(), true);  // back into its bin
              carry(part, to, false);
              break;
            }
            case K::kTurned:
            case K::kUpsideDown: {
              const Eigen::Vector3d axis =
                  mistake->kind == K::kTurned ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
              const double a = mistake->kind == K::kTurned ? mistake->deg * M_PI / 180 : M_PI;
              carry(part,
                    to * to_mid * Pose(Eigen::Quaterniond(Eigen::AngleAxisd(a, axis)), Eigen::Vector3d::Zero()) *
                        from_mid,
                    false);
              t += mistake->notice_s;
              carry(part, to, false);
              break;
            }
            case K::kOffset:
            case K::kNotSeated: {
              const double m = mistake->mm / 1000, a = mistake->towards_deg * M_PI / 180;
              const Eigen::Vector3d off = mistake->kind == K::kOffset
                                              ? Eigen::Vector3d(m * std::cos(a), m * std::sin(a), 0)
                                              : Eigen::Vector3d(0, 0, m);
              carry(part, to * Pose(Eigen::Quaterniond::Identity(), off), false);
              t += mistake->notice_s;
              carry(part, to, false);
              break;
            }
            case K::kHandOver: {
              const rig::Carry c = carry(part, to, false);
              // The hand stays over the part, 4 cm above its middle, and then goes.
              plan.script.hand.pop_back();
              const Eigen::Vector3d over = to * mid + Eigen::Vector3d(0, 0, 0.06);
              plan.script.hand.push_back({c.EndS(), over});
              plan.script.hand.push_back({c.EndS() + mistake->notice_s, over});
              plan.script.hand.push_back({c.EndS() + mistake->notice_s + o.approach_s, kAway});
              t = c.EndS() + mistake->notice_s + o.approach_s + 0.1;
              break;
            }
            case K::kExtraPart: {
              // Left standing on the bench at `at`, as it is drawn (its lowest point on the bench).
              const lesson::Part* extra = lesson.FindPart(mistake->part);
              const Eigen::AlignedBox3f b = LoadMesh(extra->mesh).Bounds();
              const Eigen::Vector3d c = (b.center() * extra->scale).cast<double>();
              const double bottom = b.min().z() * extra->scale;
              carry(mistake->part,
                    Pose(Eigen::Quaterniond::Identity(), {mistake->at.x() - c.x(), mistake->at.y() - c.y(), -bottom}),
                    false);
              carry(part, to, false);
              break;
            }
            case K::kSkip:
              break;
          }
        } else {
          carry(part, to, false);
        }
      }
      if (skip) {
        t += o.read_s;
        press(s.confirm.button);
      } else if (o.evidence_judged) {
        t += o.verify_wait_s;
      } else {
        t += o.read_s;
        press(s.confirm.button);
      }
      target = !s.next.empty() ? lesson.StepIndex(s.next) : step + 1;
    } else {
      // A step that ends on the button but draws a part's own mesh where the part goes (a part
      // too small for the depth sensor to check, in a drafted lesson): the operator puts that
      // part there first.
      for (const lesson::Model& m : s.models)
        for (const lesson::Part& p : lesson.parts)
          if (p.assembled && !p.bin.empty() && p.mesh == m.mesh && m.relative_to == p.assembled->relative_to &&
              TranslationError(m.parent_from_model, p.assembled->parent_from_part) < 1e-4 &&
              RotationErrorRad(m.parent_from_model, p.assembled->parent_from_part) < 1e-3 &&
              placed.insert(p.name).second)
            carry(p.name, p.workbench_from_part, false);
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
