#include "sar/session/session.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar::session {
namespace {
constexpr double kFaultShownS = 5.0;  ///< a fault stays on the status line this long (session time)
}  // namespace

const OptionTable<SessionOptions>& SessionOptions::Table() {
  using O = SessionOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Section("touch", &O::touch, touch::TouchOptions::Table())
                                          .Add("sensor_timeout_s", &O::sensor_timeout_s, Range::Above(0));
  return table;
}
bool SessionOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void SessionOptions::Check() const { Table().Check(*this); }

using lesson::ButtonAction;

std::string TeachingSession::Fields(std::initializer_list<std::pair<const char*, std::string>> quoted,
                                    std::initializer_list<std::pair<const char*, double>> numbers) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : quoted) j[k] = v;
  for (const auto& [k, v] : numbers) {
    if (v == std::floor(v) && std::abs(v) < 1e9) {
      j[k] = static_cast<int64_t>(v);  // counts and indices stay integers
    } else {
      j[k] = std::round(v * 1000.0) / 1000.0;
    }
  }
  return j.dump();
}

TeachingSession::TeachingSession(const lesson::Lesson& lesson,
                                 SessionLog* log,
                                 SessionOptions options,
                                 int start_step,
                                 double now,
                                 const std::string& description,
                                 const UnitInfo& unit)
    : lesson_(lesson), log_(log), options_(options) {
  options_.Check();
  SAR_CHECK(!lesson_.steps.empty());
  const bool resumed = start_step > 0;
  start_step = std::clamp(start_step, 0, static_cast<int>(lesson_.steps.size()) - 1);
  nlohmann::json start = {
      {"lesson", lesson_.source}, {"title", lesson_.title}, {"run", description}, {"resumed", resumed}};
  if (resumed) start["resumed_at"] = lesson_.steps[start_step].id;
  if (!lesson_.version.empty()) start["lesson_revision"] = lesson_.version;
  if (log_) {
    try {
      start["content_hash"] = lesson::ContentHash(lesson_);
    } catch (const InputError& e) {
      start["content_hash_error"] = e.what();  // an asset gone since the check: the session goes on
    }
  }
  if (!unit.serial.empty()) start["serial"] = unit.serial;
  if (!unit.operator_name.empty()) start["operator"] = unit.operator_name;
  if (log_ && log_->repaired()) start["log_repaired"] = true;
  std::lock_guard lock(mutex_);
  if (log_) log_->Append("session_start", now, start.dump());
  Enter(start_step, now, resumed ? "resume" : "start");
}

void TeachingSession::Enter(int step, double now, const std::string& how) {
  step_ = step;
  ++generation_;
  entered_at_ = now;
  satisfied_since_.reset();
  evidence_message_.clear();
  evidence_seen_.clear();
  problems_.clear();
  satisfied_checks_ = 0;
  evidence_last_.clear();
  progress_.clear();
  seek_finger_.clear();
  visited_.push_back(lesson_.steps[step].id);
  const lesson::Step& s = lesson_.steps[step];
  video_.reset();
  if (s.video) {
    try {
      video_duration_s_ = media::ProbeVideo(s.video->file).duration_s;
      video_.emplace(video_duration_s_, s.video->in_s, s.video->out_s, s.video->loop);
      if (s.video->autoplay) video_->Play(now);
    } catch (const InputError& e) {
      // A video that went missing since the check: the step goes on without it.
      if (log_) log_->Append("error", now, Fields({{"message", e.what()}}));
    }
  }
  if (log_) log_->Append("step_entered", now, Fields({{"step", s.id}, {"how", how}}, {{"index", step}}));
}

void TeachingSession::Leave(double now, const std::string& how) {
  if (log_) {
    log_->Append("step_left",
                 now,
                 Fields({{"step", lesson_.steps[step_].id}, {"how", how}}, {{"duration_s", now - entered_at_}}));
  }
}

bool TeachingSession::OnEvidence(const EvidenceVerdict& v, double now) {
  std::lock_guard lock(mutex_);
  if (finished_) return false;
  const lesson::Step& s = lesson_.steps[step_];
  if (s.confirm.kind != lesson::Confirmation::Kind::kEvidence) return false;
  ++evidence_checks_;
  auto fields = [&](nlohmann::json j) {
    j["step"] = s.id;
    j["kind"] = v.kind;
    j["satisfied"] = v.satisfied;
    j["paused"] = v.paused;
    if (!v.message.empty()) j["message"] = v.message;
    if (!v.problem.empty()) j["problem"] = v.problem;
    if (!v.seen.empty()) j["seen"] = v.seen;  // the part found at the place
    j["evidence"] = nlohmann::json::parse(v.json.empty() ? "{}" : v.json);
    return j.dump();
  };
  // What is seen. The operator is shown it (status line, bench, log) once two checks in a row
  // agree, or at once when the evidence holds: a single noisy check (stray readings at an empty
  // place, a pooled tilt of 4 degrees) flashes nothing.
  const std::string seen =
      v.kind + "/" + v.problem + "/" + v.seen + "/" + (v.satisfied ? "1" : "0") + "/" + (v.paused ? "1" : "0");
  const bool again = seen == evidence_last_;
  evidence_last_ = seen;
  if ((v.satisfied || again) && (seen != evidence_seen_ || v.message != evidence_message_)) {
    evidence_seen_ = seen;
    evidence_message_ = v.message;
    if (log_) log_->Append("verification", now, fields(nlohmann::json::object()));
    // What to draw on the bench: not while a hand hides the place (it may be being put right).
    problems_.clear();
    using K = lesson::BenchProblem::Kind;
    static const std::map<std::string, K> kKinds = {{"wrong_part", K::kWrongPart},
                                                    {"turned", K::kTurned},
                                                    {"offset", K::kOffset},
                                                    {"not_seated", K::kNotSeated},
                                                    {"missing", K::kMissing},
                                                    {"unknown", K::kUnknown}};
    auto k = kKinds.find(v.problem);
    if (!v.satisfied && !v.paused && k != kKinds.end()) {
      lesson::BenchProblem p;
      p.kind = k->second;
      p.part = v.part;
      p.workbench_from_target = v.workbench_from_target;
      p.seen = v.seen;
      p.workbench_from_seen = v.workbench_from_seen;
      p.turn_deg = v.turn_deg;
      p.bin = v.bin;
      problems_.push_back(p);
    }
  }
  if (!v.satisfied) {
    satisfied_since_.reset();
    satisfied_checks_ = 0;
    return false;
  }
  // The settle time counts from the oldest reading of the first check that held: its pooled
  // frames show the part there since then. Two checks in a row, whatever the settle time.
  ++satisfied_checks_;
  if (!satisfied_since_) satisfied_since_ = v.held_since_s > 0 ? std::min(now, v.held_since_s) : now;
  if (satisfied_checks_ < 2 || now - *satisfied_since_ < s.confirm.settle_s) return false;
  // Confirmed: the evidence held for the settle time.
  if (log_) {
    nlohmann::json j = nlohmann::json::object();
    j["settle_s"] = s.confirm.settle_s;
    j["held_s"] = std::round((now - *satisfied_since_) * 1000) / 1000;
    j["error_mm"] = std::round(v.error_mm * 100) / 100;
    j["error_deg"] = std::round(v.error_deg * 100) / 100;
    j["confidence"] = std::round(v.confidence * 1000) / 1000;
    log_->Append("verified", now, fields(j));
  }
  const int target = !s.next.empty() ? lesson_.StepIndex(s.next) : step_ + 1;
  Leave(now, "verified");
  if (target >= static_cast<int>(lesson_.steps.size())) {
    Finish(now);
  } else {
    Enter(target, now, "verified");
  }
  return true;
}

void TeachingSession::OnPick(const std::string& bin, double now) {
  std::lock_guard lock(mutex_);
  if (finished_ || !log_) return;
  log_->Append("pick", now, Fields({{"step", lesson_.steps[step_].id}, {"bin", bin}}));
}

void TeachingSession::Finish(double now) {
  finished_ = true;
  if (log_) log_->Append("session_end", now, Fields({}));
}

void TeachingSession::Press(const std::string& name, double now) {
  const lesson::Step& s = lesson_.steps[step_];
  const lesson::Button* b = lesson_.FindButton(name);
  if (!b) return;
  fired_at_[name] = now;
  if (log_) log_->Append("button", now, Fields({{"button", name}, {"step", s.id}}));
  const int last = static_cast<int>(lesson_.steps.size()) - 1;
  auto go = [&](int target, const std::string& how) {
    Leave(now, how);
    Enter(target, now, how);
  };
  if (auto j = s.jumps.find(name); j != s.jumps.end()) {
    go(lesson_.StepIndex(j->second), "jump");
    return;
  }
  const bool confirms = s.confirm.kind == lesson::Confirmation::Kind::kButton && s.confirm.button == name;
  if (confirms || b->action == ButtonAction::kNext) {
    const int target = !s.next.empty() ? lesson_.StepIndex(s.next) : step_ + 1;
    // A step that ends on evidence: its next button is the operator overriding the check.
    const bool overrides = s.confirm.kind == lesson::Confirmation::Kind::kEvidence;
    const std::string how = confirms ? "confirm" : overrides ? "override" : "next";
    if (target > last) {
      Leave(now, how);
      Finish(now);
    } else {
      go(target, how);
    }
    return;
  }
  switch (b->action) {
    case ButtonAction::kFirst:
      go(0, "first");
      break;
    case ButtonAction::kPrevious:
      if (step_ > 0) go(step_ - 1, "previous");
      break;
    case ButtonAction::kLast:
      go(last, "last");
      break;
    case ButtonAction::kPlayPause:
      if (video_) {
        video_->TogglePlay(now);
        if (log_) {
          log_->Append(
              "video",
              now,
              Fields({{"action", video_->playing(now) ? "play" : "pause"}}, {{"media_s", video_->MediaTime(now)}}));
        }
      }
      break;
    default:
      break;
  }
}

std::vector<touch::Region> TeachingSession::Regions() const {
  std::lock_guard lock(mutex_);
  std::vector<touch::Region> regions;
  if (finished_) return regions;
  for (const std::string& name : lesson_.steps[step_].buttons) {
    const lesson::Button* b = lesson_.FindButton(name);
    if (!b) continue;
    touch::Region r;
    r.name = name;
    r.kind = b->action == ButtonAction::kSeek ? touch::Region::Kind::kStrip : touch::Region::Kind::kButton;
    r.workbench_from_region = b->placement.workbench_from_panel;
    r.size_m = b->placement.size_mm / 1000.0;
    if (b->action == ButtonAction::kPlayPause) r.dwell_s = options_.touch.dwell_play_pause_s;
    regions.push_back(r);
  }
  return regions;
}

int TeachingSession::step_generation() const {
  std::lock_guard lock(mutex_);
  return generation_;
}

void TeachingSession::OnTouch(const std::vector<touch::TouchEvent>& events,
                              const std::map<std::string, touch::RegionReport>& reports,
                              double now) {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  progress_.clear();
  seek_finger_.clear();
  for (const auto& [name, r] : reports) {
    if (r.state == touch::RegionState::kEntering || r.state == touch::RegionState::kDwelling)
      progress_[name] = r.progress;
    if (r.fraction) seek_finger_[name] = *r.fraction;
  }
  const int generation = generation_;
  for (const touch::TouchEvent& e : events) {
    if (generation_ != generation || finished_) break;  // the step changed: later events were for the old buttons
    if (e.kind == touch::TouchEvent::Kind::kSeek) {
      if (!video_) continue;
      video_->SeekFraction(e.fraction, now);
      if (log_) {
        log_->Append("video",
                     now,
                     Fields({{"action", "seek"}, {"button", e.region}},
                            {{"fraction", e.fraction}, {"media_s", video_->MediaTime(now)}}));
      }
    } else {
      Press(e.region, now);
    }
  }
}

void TeachingSession::OnTracking(const std::string& part,
                                 bool valid,
                                 const Pose& workbench_from_part,
                                 const std::string& state,
                                 const std::string& reason,
                                 double now) {
  std::lock_guard lock(mutex_);
  tracking_ = true;
  const bool was_valid = tracked_.count(part) > 0;
  const std::string was_state = was_valid ? "tracking" : (untracked_.count(part) ? untracked_[part] : "");
  if (valid) {
    tracked_[part] = workbench_from_part;
    untracked_.erase(part);
  } else {
    tracked_.erase(part);
    untracked_[part] = state;
  }
  // Log changes between having a pose and not (not every frame's state).
  if (log_ && (valid != was_valid || was_state.empty())) {
    log_->Append("tracking",
                 now,
                 Fields({{"part", part}, {"state", valid ? "found" : "lost"}, {"reason", valid ? "" : reason}}));
  }
}

void TeachingSession::OnDepthFrame(double now) {
  std::lock_guard lock(mutex_);
  if (sensor_lost_ && log_) log_->Append("sensor", now, Fields({{"state", "back"}}, {{"gap_s", now - *last_depth_s_}}));
  sensor_lost_ = false;
  last_depth_s_ = now;
}

void TeachingSession::SetLearning(bool learning) {
  std::lock_guard lock(mutex_);
  learning_ = learning;
}

void TeachingSession::SetFault(const std::string& message, double now) {
  std::lock_guard lock(mutex_);
  fault_ = message;
  fault_at_ = now;
}

void TeachingSession::Tick(double now) {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  if (last_depth_s_ && !sensor_lost_ && now - *last_depth_s_ > options_.sensor_timeout_s) {
    sensor_lost_ = true;
    if (log_) log_->Append("sensor", now, Fields({{"state", "lost"}}));
  }
  const lesson::Step& s = lesson_.steps[step_];
  if (s.confirm.kind == lesson::Confirmation::Kind::kTimer && now - entered_at_ >= s.confirm.timer_s) {
    const int target = !s.next.empty() ? lesson_.StepIndex(s.next) : step_ + 1;
    Leave(now, "timer");
    if (target >= static_cast<int>(lesson_.steps.size())) {
      Finish(now);
    } else {
      Enter(target, now, "timer");
    }
  }
}

lesson::StepState TeachingSession::Snapshot(double now) const {
  std::lock_guard lock(mutex_);
  lesson::StepState st;
  st.step = step_;
  st.now_s = now;
  st.button_progress = progress_;
  st.button_fired_s = fired_at_;
  st.seek_finger = seek_finger_;
  if (video_) {
    st.video_s = video_->MediaTime(now);
    st.video_fraction = video_->Fraction(now);
    st.video_playing = video_->playing(now);
  }
  st.part_poses = tracked_;
  st.problems = problems_;
  if (tracking_) {
    for (const lesson::Part& p : lesson_.parts) {
      // A part that is assembled during the lesson is checked by its steps, not tracked.
      if (p.track && !p.assembled && !tracked_.count(p.name)) st.parts_lost.insert(p.name);
    }
  }
  if (!fault_.empty() && now - fault_at_ < kFaultShownS) {
    st.status = fault_;
  } else if (sensor_lost_ && last_depth_s_) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "depth sensor: no frames for %.1f s - buttons are off", now - *last_depth_s_);
    st.status = buf;
  } else if (!last_depth_s_ && now > options_.sensor_timeout_s) {
    st.status = "depth sensor: waiting for the first frame - buttons are off";
  } else if (learning_) {
    st.status = "learning the bench: keep hands off the buttons";
  } else if (finished_) {
    st.status = "lesson complete";
  } else if (!st.parts_lost.empty()) {
    st.status = "looking for the " + *st.parts_lost.begin() + " - its outline is hidden until it is found";
  } else if (!evidence_message_.empty()) {
    st.status = evidence_message_;
  }
  return st;
}

int TeachingSession::step() const {
  std::lock_guard lock(mutex_);
  return step_;
}
std::map<std::string, Pose> TeachingSession::TrackedPoses() const {
  std::lock_guard lock(mutex_);
  return tracked_;
}
bool TeachingSession::sensor_lost() const {
  std::lock_guard lock(mutex_);
  return sensor_lost_;
}
bool TeachingSession::finished() const {
  std::lock_guard lock(mutex_);
  return finished_;
}
std::vector<std::string> TeachingSession::visited() const {
  std::lock_guard lock(mutex_);
  return visited_;
}

}  // namespace sar::session
