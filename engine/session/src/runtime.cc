#include "sar/session/runtime.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "sar/core/error.h"
#include "sar/core/options.h"
#include "sar/core/paths.h"
#include "sar/core/yaml.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/lesson/compose.h"
#include "sar/rig/projector_view.h"
#include "sar/scene/scene_renderer.h"
#include "sar/tracking/tracking.h"
#include "verifier.h"

namespace sar::session {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// What an exception says, whatever its type.
std::string Describe(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const std::bad_alloc&) {
    return "out of memory";
  } catch (const std::exception& x) {
    return x.what();
  } catch (...) {
    return "an exception of an unknown type";
  }
}

// A bounded queue; pop waits up to `timeout` (or forever when negative).
template <class T>
class Queue {
 public:
  explicit Queue(size_t capacity) : capacity_(capacity) {}
  // Blocking push (simulated clock: back-pressure); `drop_oldest` never blocks (real sensors).
  void Push(T v, bool drop_oldest) {
    std::unique_lock lock(m_);
    if (drop_oldest) {
      if (q_.size() >= capacity_) q_.pop_front();
    } else {
      not_full_.wait(lock, [&] { return q_.size() < capacity_ || closed_; });
    }
    q_.push_back(std::move(v));
    not_empty_.notify_one();
  }
  bool Pop(T* out, double timeout_s) {
    std::unique_lock lock(m_);
    auto ready = [&] { return !q_.empty() || closed_; };
    if (timeout_s < 0) {
      not_empty_.wait(lock, ready);
    } else if (!not_empty_.wait_for(lock, std::chrono::duration<double>(timeout_s), ready)) {
      return false;
    }
    if (q_.empty()) return false;
    *out = std::move(q_.front());
    q_.pop_front();
    not_full_.notify_one();
    return true;
  }
  void Close() {
    std::lock_guard lock(m_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }
  bool closed() const {
    std::lock_guard lock(m_);
    return closed_ && q_.empty();
  }

 private:
  size_t capacity_;
  mutable std::mutex m_;
  std::condition_variable not_empty_, not_full_;
  std::deque<T> q_;
  bool closed_ = false;
};

// The tracking module's tracker, looking in a box around where the lesson says the part stands.
class ModelTracking final : public PartTracking {
 public:
  ModelTracking(const lesson::Part& p, const rig::Rig& rig, const std::string& cache_dir) {
    // The part's own options from the lesson (an InputError at their line and key), over the
    // defaults; what the author leaves out of the region and the support follows where the
    // lesson puts the part.
    tracking::TrackerOptions to = p.tracking ? tracking::LoadTrackerOptions(*p.tracking) : tracking::TrackerOptions();
    const auto said = [&](const char* section, const char* key) {
      if (!p.tracking) return false;
      if (!section) return p.tracking->Has(key);
      const std::optional<YamlNode> s = p.tracking->Find(section);
      return s && s->IsMap() && s->Has(key);
    };
    // The faces a sensor above the bench sees where the lesson puts the part.
    to.model.up_in_model = registration::ModelOptions::UpFrom(p.workbench_from_part);
    const auto model = registration::Model::Prepare(LoadMesh(p.mesh), p.scale, to.model, cache_dir);
    const Eigen::Vector3d c = p.workbench_from_part.translation();
    const double reach = 0.5 * model->bounds().sizes().cast<double>().norm() + 0.08;
    if (!said("preprocess", "region_min") && !said("preprocess", "region_max")) {
      to.preprocess.region = Eigen::AlignedBox3d(Eigen::Vector3d(c.x() - reach, c.y() - reach, c.z() + 0.008),
                                                 Eigen::Vector3d(c.x() + reach, c.y() + reach, c.z() + 0.35));
    }
    if (!said(nullptr, "support_z_m")) to.support_z_m = c.z();
    tracker_ =
        std::make_unique<tracking::PartTracker>(model, rig.depth.intrinsics, rig.depth.workbench_from_device, to);
  }
  PartSighting Update(const DepthFrame& frame) override {
    const tracking::PoseEstimate e = tracker_->Update(frame);
    return {e.valid, e.workbench_from_part, tracking::ToString(e.state), e.reason};
  }

 private:
  std::unique_ptr<tracking::PartTracker> tracker_;
};

struct Arrived {
  DepthFrame frame;
  Clock::time_point arrival;
};

struct Snap {
  lesson::StepState state;
  double t = 0;
  Clock::time_point reflects;  ///< arrival of the newest depth frame this state includes
  Clock::time_point ready;
  bool last = false;
};

cv::Mat ToBgr(const Image& img) {
  cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<uint8_t*>(img.rgba.data())), bgr;
  cv::cvtColor(rgba, bgr, cv::COLOR_RGBA2BGR);
  return bgr;
}

// One session run: the threads are its methods, the state they share its members.
class Runtime {
 public:
  Runtime(const lesson::Lesson& lesson, const rig::Rig& rig, SessionLog& log, int start_step, const RuntimeOptions& o);
  RuntimeReport Run();

 private:
  struct Tracked {
    std::string name;
    std::unique_ptr<PartTracking> tracker;
    std::string last_error;  ///< the last error logged for it (each new message is logged once)
  };

  double Wall() const { return Seconds(wall0_, Clock::now()); }
  double Now() const { return o_.simulated_clock ? last_t_.load() : Wall(); }
  void SensorLoop();
  void ProcessingLoop();
  void ProcessFrame(Arrived a, double now);
  void TrackingLoop();
  void TrackParts(const DepthFrame& f, double now);  ///< the standing parts, then the step's evidence
  void TrackStandingParts(const DepthFrame& f, double now);
  void RenderLoop();
  void RenderFrame(const Snap& snap);
  void CheckOutlines(const lesson::StepState& st, double t);
  /// Logs an "error" event, shows it on the status line and keeps it for the report. Never throws.
  void Report(const std::string& thread, const std::string& message, const std::string& action);
  /// Ends the session (the first reason stays); aborted: on request (quit key, signal), not a failure.
  void StopWith(const std::string& why, bool aborted = false);

  const lesson::Lesson& lesson_;
  const rig::Rig& rig_;
  SessionLog& log_;
  const RuntimeOptions& o_;
  const Clock::time_point wall0_ = Clock::now();
  std::atomic<bool> stop_{false};
  std::atomic<double> last_t_{0};

  // The renderer's side (made first: its GL context exists before the sensor thread makes one).
  std::unique_ptr<gfx::Platform> platform_;
  View view_;
  std::unique_ptr<lesson::LessonComposer> composer_;
  std::unique_ptr<SceneRenderer> renderer_;
  std::unique_ptr<devices::BenchCamera> camera_;
  std::unique_ptr<OutlineCheck> outline_check_;  ///< with the camera, when asked for
  std::map<std::string, std::pair<std::shared_ptr<const Mesh>, double>> part_meshes_;  ///< its parts (mesh, scale)
  cv::VideoWriter projector_video_, camera_video_;
  // The session and its touch detector and trackers.
  std::unique_ptr<TeachingSession> session_;  ///< made once the outputs are open (it starts the log)
  touch::TouchDetector detector_;
  std::vector<Tracked> trackers_;
  std::unique_ptr<StepVerifier> verifier_;  ///< when a step ends on evidence
  std::string verifier_error_;

  Queue<Arrived> frames_;
  Queue<Snap> snaps_;
  // Tracking thread (wall clock): the newest frame, when it is free.
  std::mutex track_mutex_;
  std::condition_variable track_wake_;
  std::optional<DepthFrame> track_frame_;

  // The processing thread's.
  bool learning_ = true;
  int generation_ = -1;
  Clock::time_point newest_arrival_ = Clock::now();
  // The render thread's.
  int last_step_ = -1;
  std::set<std::string> problems_pictured_;  // step/problem kinds with pictures
  double next_camera_ = 0;
  double next_outline_check_ = 0;
  uint64_t check_frames_ = 0;

  // Written by one thread each, read after the joins.
  std::vector<double> touch_ms_, tracking_ms_, tracking_thread_ms_, render_ms_, latency_ms_;
  int sensor_gaps_ = 0;
  double session_end_t_ = 0;
  std::mutex report_mutex_;  ///< guards the two below (any thread)
  std::vector<std::string> errors_;
  std::string stopped_by_;
  bool aborted_ = false;
  RuntimeReport report_;  ///< the render thread's counters
};

Runtime::Runtime(
    const lesson::Lesson& lesson, const rig::Rig& rig, SessionLog& log, int start_step, const RuntimeOptions& o)
    : lesson_(lesson),
      rig_(rig),
      log_(log),
      o_(o),
      platform_(o.window ? devices::OpenProjectorWindow(rig, "sar teach: " + lesson.title) : gfx::CreatePlatform()),
      view_(rig::ProjectorView(rig)),
      detector_(rig.depth.intrinsics, rig.depth.workbench_from_device, o.session.touch),
      frames_(o.simulated_clock ? 4 : 2),
      snaps_(o.simulated_clock ? 8 : 1) {
  o.Check();
  if (!rig.calibrated) {
    throw InputError({rig.source, 0, 0, "calibration"},
                     "the rig is not calibrated yet (load it with devices::LoadCalibratedRig, as sar teach does)");
  }
  lesson::ComposerOptions co;
  co.wait_for_video = o.simulated_clock;
  composer_ = std::make_unique<lesson::LessonComposer>(lesson, view_, co);
  renderer_ = std::make_unique<SceneRenderer>(*platform_);
  if (!o.out_dir.empty()) {
    std::filesystem::create_directories(o.out_dir);
    projector_video_.open(o.out_dir + "/projector.avi",
                          cv::CAP_FFMPEG,
                          cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                          o.render_fps,
                          cv::Size(view_.intrinsics.width, view_.intrinsics.height));
    if (!projector_video_.isOpened()) {
      throw InputError({o.out_dir + "/projector.avi", 0, 0, ""}, "cannot write the video");
    }
    if (o.camera_fps > 0 || o.outline_check.every_s > 0)
      camera_ = devices::OpenBenchCamera(rig, *platform_, o.operator_script);
    if (camera_ && o.camera_fps > 0) {
      camera_video_.open(o.out_dir + "/camera.avi",
                         cv::CAP_FFMPEG,
                         cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                         o.camera_fps,
                         cv::Size(rig.camera.intrinsics.width / 2, rig.camera.intrinsics.height / 2));
    }
  }
  if (camera_ && o.outline_check.every_s > 0 && o.track_parts) {
    outline_check_ = std::make_unique<OutlineCheck>(rig, *platform_, o.outline_check);
    for (const lesson::Part& p : lesson.parts)
      if (!p.mesh.empty()) part_meshes_[p.name] = {std::make_shared<const Mesh>(LoadMesh(p.mesh)), p.scale};
    next_outline_check_ = o.outline_check.every_s;
  } else if (o.outline_check.every_s > 0 && o.progress) {
    std::fprintf(stderr,
                 "sar teach: the outline check is off: it needs %s\n",
                 !o.track_parts      ? "tracked parts"
                 : o.out_dir.empty() ? "the headless output (no --window)"
                                     : "a camera the session can read (the simulated rig's; a real camera: #14)");
  }
  session_ = std::make_unique<TeachingSession>(
      lesson,
      &log,
      o.session,
      start_step,
      0.0,
      std::string(o.simulated_clock ? "simulated clock" : "wall clock") + ", rig " + rig.source,
      o.unit);
  if (o.track_parts) {
    if (!o.model_cache_dir.empty()) std::filesystem::create_directories(o.model_cache_dir);
    for (const lesson::Part& p : lesson.parts) {
      // Not tracked: its content stays where the lesson puts it. Assembled during the lesson:
      // its steps check it (the verifier), it is not followed from the start.
      if (!p.track || p.assembled) continue;
      trackers_.push_back(
          {p.name,
           o.make_tracker ? o.make_tracker(p) : std::make_unique<ModelTracking>(p, rig, o.model_cache_dir),
           ""});
    }
    const bool evidence = std::any_of(lesson.steps.begin(), lesson.steps.end(), [](const lesson::Step& s) {
      return s.confirm.kind == lesson::Confirmation::Kind::kEvidence;
    });
    if (evidence) verifier_ = std::make_unique<StepVerifier>(lesson, rig, o.model_cache_dir);
  }
}

void Runtime::Report(const std::string& thread, const std::string& message, const std::string& action) {
  const double t = Now();
  {
    std::lock_guard lock(report_mutex_);
    errors_.push_back(thread + ": " + message);
  }
  try {
    nlohmann::json j = {{"thread", thread}, {"message", message}, {"action", action}};
    log_.Append("error", t, j.dump());
  } catch (...) {
    // The log itself failed (disk full, ...): the report and the status line still say it.
  }
  try {
    session_->SetFault("error in the " + thread + ": " + message + " - " + action, t);
  } catch (...) {
  }
  if (o_.progress)
    std::fprintf(stderr, "sar teach: error in the %s: %s (%s)\n", thread.c_str(), message.c_str(), action.c_str());
}

void Runtime::StopWith(const std::string& why, bool aborted) {
  {
    std::lock_guard lock(report_mutex_);
    if (stopped_by_.empty()) stopped_by_ = why, aborted_ = aborted;
  }
  stop_ = true;
  frames_.Close();
  snaps_.Close();
  std::lock_guard lock(track_mutex_);
  track_wake_.notify_all();
}

// Sensor thread: frames into the queue. A source that throws is opened again (its frames go on
// from the next index); one that fails sensor_retries times in a row ends the session.
void Runtime::SensorLoop() {
  int failures = 0;
  uint64_t next_index = 0;
  while (!stop_) {
    try {
      std::unique_ptr<FrameSource> source;
      if (o_.make_source) {
        source = o_.make_source();
      } else {
        devices::DepthSourceOptions so;
        so.script = o_.operator_script;
        so.pace_real_time = !o_.simulated_clock;
        so.first_frame = next_index;
        source = devices::OpenDepthSource(rig_, so);
      }
      bool ended = false;
      while (!stop_) {
        std::optional<DepthFrame> f = source->NextDepth();
        if (!f) {
          ended = true;  // end of a replay
          break;
        }
        failures = 0;
        next_index = f->index + 1;
        frames_.Push({std::move(*f), Clock::now()}, /*drop_oldest=*/!o_.simulated_clock);
      }
      if (ended) break;
    } catch (...) {
      const std::string what = Describe(std::current_exception());
      if (++failures > o_.sensor_retries) {
        Report("sensor thread",
               what,
               "gave up after " + std::to_string(o_.sensor_retries) + " reopenings; session stopped");
        StopWith("the depth sensor failed: " + what);
        break;
      }
      Report("sensor thread", what, "opening the sensor again");
      if (!o_.simulated_clock) {
        for (int i = 0; i < 20 && !stop_; ++i) {
          std::this_thread::sleep_for(std::chrono::duration<double>(o_.sensor_retry_s / 20));
        }
      }
    }
  }
  frames_.Close();
}

void Runtime::TrackParts(const DepthFrame& f, double now) {
  TrackStandingParts(f, now);
  if (!verifier_) return;
  try {
    Verdict v;
    const bool judged = verifier_->Add(f, session_->step(), session_->TrackedPoses(), &v);
    for (const std::string& bin : verifier_->TakePicks()) session_->OnPick(bin, now);
    if (judged && session_->OnEvidence(v, now)) verifier_->Confirmed(v);
    verifier_error_.clear();
  } catch (...) {
    const std::string what = Describe(std::current_exception());
    if (what != verifier_error_)
      Report("tracking thread", "verification: " + what, "the step waits for its next button");
    verifier_error_ = what;
  }
}

void Runtime::TrackStandingParts(const DepthFrame& f, double now) {
  for (Tracked& t : trackers_) {
    try {
      const PartSighting s = t.tracker->Update(f);
      session_->OnTracking(t.name, s.valid, s.workbench_from_part, s.state, s.reason, now);
      t.last_error.clear();
    } catch (...) {
      // Its content is hidden (no pose) until an update succeeds again.
      const std::string what = Describe(std::current_exception());
      session_->OnTracking(t.name, false, Pose(), "error", what, now);
      if (what != t.last_error)
        Report("tracking thread", t.name + ": " + what, "its content is hidden until it is found");
      t.last_error = what;
    }
  }
}

// Tracking thread (wall clock only): the newest frame, when it is free.
void Runtime::TrackingLoop() {
  while (true) {
    DepthFrame f;
    {
      std::unique_lock lock(track_mutex_);
      track_wake_.wait(lock, [&] { return stop_ || track_frame_.has_value(); });
      if (stop_) break;
      f = std::move(*track_frame_);
      track_frame_.reset();
    }
    const auto t0 = Clock::now();
    TrackParts(f, Wall());
    tracking_thread_ms_.push_back(1000.0 * Seconds(t0, Clock::now()));
  }
}

// Touch and the session for one depth frame, then the parts.
void Runtime::ProcessFrame(Arrived a, double now) {
  DepthFrame f = std::move(a.frame);
  f.timestamp_s = now;
  const auto t0 = Clock::now();
  newest_arrival_ = a.arrival;
  session_->OnDepthFrame(now);
  if (learning_) {
    if (detector_.LearnBackground(f)) {
      learning_ = false;
      session_->SetLearning(false);
    }
  } else {
    if (session_->step_generation() != generation_) {
      generation_ = session_->step_generation();
      detector_.SetRegions(session_->Regions());
      detector_.Reset();  // a finger still on the button just pressed must lift first
    }
    const auto events = detector_.Process(f);
    session_->OnTouch(events, detector_.reports(), now);
  }
  const auto t1 = Clock::now();
  touch_ms_.push_back(1000.0 * Seconds(t0, t1));
  if (trackers_.empty() && !verifier_) return;
  if (o_.simulated_clock) {
    // In step with the frames: the same result on any machine.
    TrackParts(f, now);
    tracking_ms_.push_back(1000.0 * Seconds(t1, Clock::now()));
  } else {
    // The tracking thread takes the newest frame when it is free (a search takes ~0.2 s;
    // touches must not wait for it).
    std::lock_guard lock(track_mutex_);
    track_frame_ = std::move(f);
    track_wake_.notify_one();
  }
}

// Processing thread: frames -> touch, session, tracking (simulated clock) -> snapshots. An error
// in one frame is logged and the next frame goes on; processing_error_limit in a row end the
// session.
void Runtime::ProcessingLoop() {
  double next_render = 0;
  int errors_in_a_row = 0;
  session_->SetLearning(true);
  auto push_snapshot = [&](double t, bool last) {
    snaps_.Push({session_->Snapshot(t), t, newest_arrival_, Clock::now(), last}, /*drop_oldest=*/!o_.simulated_clock);
  };
  while (!stop_) {
    if (o_.stop_request) {
      if (std::string why = o_.stop_request(); !why.empty()) {
        StopWith(why, /*aborted=*/true);
        break;
      }
    }
    Arrived a;
    const bool got = frames_.Pop(&a, o_.simulated_clock ? -1.0 : 0.05);
    if (!got && frames_.closed() && o_.simulated_clock) break;
    const double now = o_.simulated_clock ? (got ? a.frame.timestamp_s : next_render) : Wall();
    last_t_ = now;
    try {
      if (got) ProcessFrame(std::move(a), now);
      const bool was_lost = session_->sensor_lost();
      session_->Tick(now);
      if (!was_lost && session_->sensor_lost()) ++sensor_gaps_;
      errors_in_a_row = 0;
    } catch (...) {
      const std::string what = Describe(std::current_exception());
      if (++errors_in_a_row >= o_.processing_error_limit) {
        Report("processing thread", what, std::to_string(errors_in_a_row) + " errors in a row; session stopped");
        StopWith("processing failed: " + what);
        break;
      }
      Report("processing thread", what, "this frame is skipped");
    }
    try {
      const bool done = session_->finished() || now >= o_.max_s;
      if (o_.simulated_clock) {
        while (now >= next_render || done) {
          push_snapshot(std::min(next_render, now), done);
          next_render += 1.0 / o_.render_fps;
          if (done) break;
        }
      } else {
        push_snapshot(now, done);
      }
      if (done) {
        session_end_t_ = now;
        break;
      }
    } catch (...) {
      const std::string what = Describe(std::current_exception());
      Report("processing thread", what, "session stopped");
      StopWith("processing failed: " + what);
      break;
    }
  }
  if (session_end_t_ == 0) session_end_t_ = last_t_;
  snaps_.Close();
}

// One projector frame: compose, draw, show or write it, and the camera's view of the bench.
void Runtime::RenderFrame(const Snap& snap) {
  const auto t0 = Clock::now();
  const lesson::StepState& st = snap.state;
  if (!st.status.empty() && report_.statuses.size() < 200 &&
      std::find(report_.statuses.begin(), report_.statuses.end(), st.status) == report_.statuses.end()) {
    report_.statuses.push_back(st.status);
  }
  gfx::RenderTarget& target = renderer_->Draw(composer_->Compose(st), view_);
  Image frame;
  if (o_.window) {
    int fw = 0, fh = 0;
    platform_->FramebufferSize(&fw, &fh);
    target.BlitToWindow(fw, fh);
    platform_->SwapBuffers();
    platform_->PollEvents();
    if (platform_->ShouldClose()) StopWith("the quit key (or the window closed)", /*aborted=*/true);
  }
  if (!o_.out_dir.empty() || camera_ || o_.on_projector_frame) frame = target.Read();
  if (projector_video_.isOpened()) projector_video_.write(ToBgr(frame));
  const auto done = Clock::now();
  render_ms_.push_back(1000.0 * Seconds(t0, done));
  latency_ms_.push_back(1000.0 * Seconds(snap.reflects, done));
  ++report_.projector_frames;
  if (o_.on_projector_frame) o_.on_projector_frame(frame, st, snap.t);
  const bool new_step = st.step != last_step_;
  const std::string step_name = o_.out_dir + "/step_" + ZeroPadded(st.step + 1, 2) + "_" + lesson_.steps[st.step].id;
  // A problem drawn on the bench for the first time at this step (and its blinking parts lit):
  // pictures of it too, projector and camera.
  std::string problem_name;
  if (!st.problems.empty() && std::fmod(st.now_s * 2.0, 1.0) < 0.5) {
    const std::string key = std::to_string(st.step) + "/" + lesson::ToString(st.problems.front().kind);
    if (problems_pictured_.insert(key).second)
      problem_name = step_name + "_problem_" + lesson::ToString(st.problems.front().kind);
  }
  if (!problem_name.empty() && !o_.out_dir.empty()) {
    SavePng(problem_name + "_projector.png", frame);
    if (camera_)
      SavePng(problem_name + "_camera.png", camera_->Capture(frame, snap.t, 1000000 + report_.camera_frames));
  }
  if (camera_ && o_.camera_fps > 0 && (snap.t >= next_camera_ || new_step)) {
    const Image shot = camera_->Capture(frame, snap.t, static_cast<uint64_t>(report_.camera_frames));
    cv::Mat half;
    cv::resize(ToBgr(shot), half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    camera_video_.write(half);
    if (new_step) SavePng(step_name + "_camera.png", shot);
    ++report_.camera_frames;
    if (snap.t >= next_camera_) next_camera_ += 1.0 / o_.camera_fps;
  }
  if (outline_check_ && snap.t >= next_outline_check_) {
    next_outline_check_ += o_.outline_check.every_s;
    try {
      CheckOutlines(st, snap.t);
    } catch (const std::exception& e) {  // an optional check: it stops, the session goes on
      Report("outline check", e.what(), "the outline check is off for the rest of the session");
      outline_check_.reset();
    }
  }
  if (new_step) {
    if (!o_.out_dir.empty()) SavePng(step_name + "_projector.png", frame);
    if (o_.progress) {
      std::printf("[%6.1f s] step %d/%zu  %s: %s\n",
                  snap.t,
                  st.step + 1,
                  lesson_.steps.size(),
                  lesson_.steps[st.step].id.c_str(),
                  lesson_.steps[st.step].title.c_str());
      std::fflush(stdout);
    }
    last_step_ = st.step;
  }
}

// The outline check of every tracked part the session shows (not lost): two camera frames each,
// shown in place of the lesson's (they are not in projector.avi), and an "outline_check" event.
void Runtime::CheckOutlines(const lesson::StepState& st, double t) {
  for (const auto& [name, pose] : st.part_poses) {
    if (st.parts_lost.count(name) || !part_meshes_.count(name)) continue;
    const auto& [mesh, scale] = part_meshes_.at(name);
    const CaptureFn capture = [&](const Image& image) {
      return camera_->Capture(image, t, (uint64_t{1} << 40) + check_frames_++);  // a noise of their own
    };
    OutlineReading r = outline_check_->Measure(capture, mesh, scale, pose);
    r.centre_line.clear(), r.distance_px.clear();
    nlohmann::json j = {{"part", name},
                        {"valid", r.valid},
                        {"pixels", r.pixels},
                        {"matched", r.matched},
                        {"median_mm", r.median_mm},
                        {"p95_mm", r.p95_mm},
                        {"max_mm", r.max_mm}};
    if (!r.valid) j["reason"] = r.reason;
    log_.Append("outline_check", t, j.dump());
    report_.outline_checks.push_back({t, name, r});
  }
}

// Render loop (the calling thread): simulated clock, every snapshot; wall clock, the newest at the
// render rate. An error here ends the session cleanly: the log stays resumable.
void Runtime::RenderLoop() {
  Snap snap;
  auto real_next = Clock::now();
  try {
    while (!stop_) {
      if (o_.simulated_clock) {
        if (!snaps_.Pop(&snap, -1.0)) break;
      } else {
        // Draw at the render rate from the newest snapshot; never wait for the sensor.
        std::this_thread::sleep_until(real_next);
        real_next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o_.render_fps));
        Snap newest;
        bool any = false;
        while (snaps_.Pop(&newest, 0.0)) any = true, snap = newest;
        if (!any) {
          if (snaps_.closed()) break;
          // No new state: draw the session as it is now (the status line ages).
          snap = {session_->Snapshot(Wall()), Wall(), snap.reflects, Clock::now(), false};
        }
      }
      RenderFrame(snap);
      if (snap.last) break;
    }
  } catch (...) {
    const std::string what = Describe(std::current_exception());
    Report("render thread", what, "session stopped; run it again to resume");
    StopWith("rendering failed: " + what);
  }
}

RuntimeReport Runtime::Run() {
  std::thread sensor([this] { SensorLoop(); });
  std::thread tracking;
  if (!o_.simulated_clock && !trackers_.empty()) tracking = std::thread([this] { TrackingLoop(); });
  std::thread processing([this] { ProcessingLoop(); });
  RenderLoop();
  stop_ = true;
  frames_.Close();
  snaps_.Close();
  processing.join();
  sensor.join();
  {
    std::lock_guard lock(track_mutex_);
    track_wake_.notify_all();
  }
  if (tracking.joinable()) tracking.join();
  if (!o_.simulated_clock) tracking_ms_ = tracking_thread_ms_;

  RuntimeReport report = std::move(report_);
  report.finished = session_->finished();
  report.errors = errors_;
  report.stopped_by = report.finished ? "" : stopped_by_;
  report.aborted = !report.stopped_by.empty() && aborted_;
  if (!report.stopped_by.empty()) {
    try {
      log_.Append("session_stopped",
                  session_end_t_,
                  nlohmann::json({{"reason", report.stopped_by}, {"aborted", report.aborted}}).dump());
    } catch (...) {
    }
  }
  report.session_s = session_end_t_;
  report.visited = session_->visited();
  report.touch_ms = Summarise(touch_ms_);
  report.tracking_ms = Summarise(tracking_ms_);
  report.render_ms = Summarise(render_ms_);
  report.latency_ms = Summarise(latency_ms_);
  report.sensor_gaps = sensor_gaps_;
  report.simulated_clock = o_.simulated_clock;
  report.cycle_times = CycleTimes(lesson_, log_.CurrentSession());
  // The steps that end on evidence: how each visit ended, and what was seen.
  RuntimeReport::StepVerification current;
  double entered = -1, picked = -1, seen = -1;
  for (const LogEvent& e : log_.CurrentSession()) {
    if (e.event == "step_entered") entered = e.t, picked = -1, seen = -1;
    if (e.event != "verification" && e.event != "verified" && e.event != "step_left" && e.event != "pick") continue;
    const nlohmann::json j = nlohmann::json::parse(e.json, nullptr, false);
    if (j.is_discarded()) continue;
    const std::string step = j.value("step", "");
    const int index = lesson_.StepIndex(step);
    if (index < 0 || lesson_.steps[static_cast<size_t>(index)].confirm.kind != lesson::Confirmation::Kind::kEvidence)
      continue;
    current.step = step;
    if (e.event == "pick" && picked < 0) picked = e.t;
    // The part first found at its place: the verdict names what is there.
    if ((e.event == "verification" || e.event == "verified") && seen < 0 && !j.value("seen", "").empty()) seen = e.t;
    if (e.event == "verification") {
      const std::string problem = j.value("problem", "");
      if (!j.value("satisfied", false) && !j.value("paused", false) && !problem.empty() && problem != "missing" &&
          std::find(current.problems.begin(), current.problems.end(), problem) == current.problems.end())
        current.problems.push_back(problem);
    } else if (e.event == "verified") {
      current.error_mm = j.value("error_mm", 0.0);
      current.error_deg = j.value("error_deg", 0.0);
      current.confidence = j.value("confidence", 0.0);
    } else if (e.event == "step_left") {
      current.how = j.value("how", "");
      current.step_s = j.value("duration_s", 0.0);
      if (entered >= 0) {
        if (picked >= 0) current.pick_s = picked - entered;
        if (seen >= 0) {
          current.place_s = seen - (picked >= 0 ? picked : entered);
          current.verify_s = e.t - seen;
        }
      }
      report.verifications.push_back(current);
      current = {};
    }
  }
  if (o_.progress) std::printf("%s\n", report.Summary(lesson_).c_str());
  return report;
}

}  // namespace

std::string RuntimeReport::Summary(const lesson::Lesson& lesson) const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(1);
  os << (finished ? "lesson complete" : "lesson NOT complete") << " after " << session_s << " s";
  if (!stopped_by.empty()) os << " (stopped: " << stopped_by << ")";
  os << "; cycle time per step:\n";
  double total = 0;
  for (size_t i = 0; i < cycle_times.size(); ++i) {
    const StepTime& c = cycle_times[i];
    os << "  " << ZeroPadded(i + 1, 2) << "  " << c.id;
    for (size_t k = c.id.size(); k < 14; ++k) os << ' ';
    os << c.total_s << " s" << (c.visits > 1 ? "  (" + std::to_string(c.visits) + " visits)" : "") << "  "
       << lesson.steps[i].title << "\n";
    total += c.total_s;
  }
  os << "  total         " << total << " s\n";
  os.precision(2);
  os << "touch " << touch_ms.median << " ms per depth frame (p95 " << touch_ms.p95 << ")";
  if (tracking_ms.count) os << ", part tracking " << tracking_ms.median << " ms (p95 " << tracking_ms.p95 << ")";
  os << ", render " << render_ms.median << " ms per projector frame (p95 " << render_ms.p95 << ")";
  if (simulated_clock) {
    os << "; latency: frames are queued on the simulated clock, measure it with --clock real";
  } else {
    os << ", depth frame -> projector frame " << latency_ms.median << " ms (p95 " << latency_ms.p95 << ")";
  }
  if (!outline_checks.empty()) {
    std::vector<double> medians;
    for (const OutlineCheckEntry& e : outline_checks)
      if (e.reading.valid) medians.push_back(e.reading.median_mm);
    std::sort(medians.begin(), medians.end());
    os << "\noutline check: " << outline_checks.size() << " readings, " << medians.size() << " with a figure";
    if (!medians.empty()) {
      os << "; the outline lies a median " << medians[medians.size() / 2] << " mm from the part's edges (worst check "
         << medians.back() << " mm)";
    }
  }
  if (!verifications.empty()) {
    os << "\nsteps that end on what the sensors see:";
    for (const StepVerification& v : verifications) {
      os << "\n  " << v.step;
      for (size_t k = v.step.size(); k < 14; ++k) os << ' ';
      os.precision(1);
      os << v.how << " after " << v.step_s << " s";
      if (v.how == "verified") {
        os << ", " << v.error_mm << " mm and " << v.error_deg << " deg from where it goes";
        os.precision(2);
        os << ", confidence " << v.confidence;
      }
      for (size_t k = 0; k < v.problems.size(); ++k) os << (k ? ", " : "; shown: ") << v.problems[k];
      if (v.place_s >= 0) {
        os.precision(1);
        os << "\n" << std::string(16, ' ');
        if (v.pick_s >= 0) {
          os << "pick " << v.pick_s << " s, place ";
        } else {
          os << "(no pick seen) to the place ";
        }
        os << v.place_s << " s, verify " << v.verify_s << " s";
      }
    }
  }
  if (!errors.empty()) os << "\n" << errors.size() << " error(s) caught, the first: " << errors.front();
  return os.str();
}

const OptionTable<RuntimeOptions>& RuntimeOptions::Table() {
  using O = RuntimeOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("render_fps", &O::render_fps, Range::Between(0.1, 240))
                                          .Add("camera_fps", &O::camera_fps, Range::Between(0, 60))
                                          .Add("max_s", &O::max_s, Range::Above(0))
                                          .Add("track_parts", &O::track_parts)
                                          .Add("sensor_retries", &O::sensor_retries, Range::AtLeast(0))
                                          .Add("sensor_retry_s", &O::sensor_retry_s, Range::AtLeast(0))
                                          .Add("processing_error_limit", &O::processing_error_limit, Range::AtLeast(1))
                                          .Section("session", &O::session, SessionOptions::Table())
                                          .Section("outline_check", &O::outline_check, OutlineCheckOptions::Table());
  return table;
}
bool RuntimeOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void RuntimeOptions::Check() const { Table().Check(*this); }

touch::TouchOptions RigTouchOptions(const rig::Rig& rig) {
  return rig.touch ? touch::LoadTouchOptions(*rig.touch) : touch::TouchOptions();
}

RuntimeReport RunSession(
    const lesson::Lesson& lesson, const rig::Rig& rig, SessionLog& log, int start_step, const RuntimeOptions& options) {
  Runtime runtime(lesson, rig, log, start_step, options);
  return runtime.Run();
}

}  // namespace sar::session
