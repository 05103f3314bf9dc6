#include "sar/session/runtime.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/gfx/platform.h"
#include "sar/lesson/compose.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/tracking.h"

namespace sar::session {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

Stats Summarise(std::vector<double> v) {
  Stats s;
  s.count = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median = v[v.size() / 2];
  s.p95 = v[std::min(v.size() - 1, v.size() * 95 / 100)];
  s.max = v.back();
  return s;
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

class SimDepthSource final : public FrameSource {
 public:
  SimDepthSource(const Rig& rig, std::vector<HandKeyframe> hand, bool pace)
      : platform_(gfx::CreatePlatform()), sim_(rig, *platform_), pace_(pace), fps_(rig.depth.fps), start_(Clock::now()) {
    sim_.SetHand(std::move(hand));
  }
  std::string Describe() const override { return "simulated depth sensor"; }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return false; }
  std::optional<DepthFrame> NextDepth() override {
    if (pace_) {
      // A real sensor does not wait for us: when rendering a frame takes longer than a frame
      // period, the frames in between are gone.
      const double elapsed = Seconds(start_, Clock::now());
      index_ = std::max<uint64_t>(index_, static_cast<uint64_t>(elapsed * fps_));
      const double due = static_cast<double>(index_) / fps_;
      std::this_thread::sleep_until(start_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(due)));
    }
    const double t = static_cast<double>(index_) / fps_;
    platform_->MakeCurrent();
    return sim_.RenderDepth(t, index_++);
  }
  std::optional<ColorFrame> NextColor() override { return std::nullopt; }

 private:
  std::unique_ptr<gfx::Platform> platform_;
  Simulator sim_;
  bool pace_;
  double fps_;
  Clock::time_point start_;
  uint64_t index_ = 0;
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

}  // namespace

std::unique_ptr<FrameSource> MakeSimDepthSource(const Rig& rig, std::vector<HandKeyframe> hand, bool pace_real_time) {
  return std::make_unique<SimDepthSource>(rig, std::move(hand), pace_real_time);
}

std::string RuntimeReport::Summary(const lesson::Lesson& lesson) const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(1);
  os << (finished ? "lesson complete" : "lesson NOT complete") << " after " << session_s << " s; cycle time per step:\n";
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
  os << ", render " << render_ms.median
     << " ms per projector frame (p95 " << render_ms.p95 << ")";
  if (simulated_clock) {
    os << "; latency: frames are queued on the simulated clock, measure it with --clock real";
  } else {
    os << ", depth frame -> projector frame " << latency_ms.median << " ms (p95 " << latency_ms.p95 << ")";
  }
  return os.str();
}

RuntimeReport RunSession(const lesson::Lesson& lesson, const Rig& rig, SessionLog& log, int start_step,
                         const RuntimeOptions& o) {
  SAR_CHECK(o.render_fps > 0);
  RuntimeReport report;
  const auto wall0 = Clock::now();
  auto wall = [&] { return Seconds(wall0, Clock::now()); };
  std::atomic<bool> stop{false};
  std::string sensor_error;
  std::mutex error_mutex;

  // The renderer first: its GL context exists before the sensor thread makes its own.
  auto platform = gfx::CreatePlatform(
      {o.window ? gfx::PlatformKind::kWindow : gfx::PlatformKind::kAuto, rig.projector.intrinsics.width,
       rig.projector.intrinsics.height, o.window ? rig.projector.monitor : -1, "sar teach: " + lesson.title, true});
  const View view = ProjectorView(rig);
  lesson::ComposerOptions co;
  co.wait_for_video = o.simulated_clock;
  lesson::LessonComposer composer(lesson, view, co);
  SceneRenderer renderer(*platform);
  std::unique_ptr<Simulator> camera_sim;
  cv::VideoWriter projector_video, camera_video;
  if (!o.out_dir.empty()) {
    std::filesystem::create_directories(o.out_dir);
    projector_video.open(o.out_dir + "/projector.avi", cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                         o.render_fps, cv::Size(view.intrinsics.width, view.intrinsics.height));
    if (!projector_video.isOpened()) throw InputError({o.out_dir + "/projector.avi", 0, 0, ""}, "cannot write the video");
    if (o.camera_fps > 0 && rig.camera.driver == "sim") {
      camera_sim = std::make_unique<Simulator>(rig, *platform);
      camera_sim->SetHand(o.operator_hand);
      camera_video.open(o.out_dir + "/camera.avi", cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                        o.camera_fps, cv::Size(rig.camera.intrinsics.width / 2, rig.camera.intrinsics.height / 2));
    }
  }
  // The session and its touch detector.
  TeachingSession session(lesson, &log, o.session, start_step, 0.0,
                          std::string(o.simulated_clock ? "simulated clock" : "wall clock") + ", rig " + rig.source);
  touch::TouchDetector detector(rig.depth.intrinsics, rig.depth.workbench_from_device, o.session.touch);

  // A tracker per lesson part, looking in a box around where the lesson says the part stands.
  struct Tracked {
    std::string name;
    std::unique_ptr<tracking::PartTracker> tracker;
  };
  std::vector<Tracked> trackers;
  if (o.track_parts) {
    if (!o.model_cache_dir.empty()) std::filesystem::create_directories(o.model_cache_dir);
    for (const lesson::Part& p : lesson.parts) {
      tracking::TrackerOptions to;
      const auto model = tracking::PartModel::Prepare(LoadMesh(p.mesh), p.scale, to.model, o.model_cache_dir);
      const Eigen::Vector3d c = p.workbench_from_part.translation();
      const double reach = 0.5 * model->bounds().sizes().cast<double>().norm() + 0.08;
      to.preprocess.region = Eigen::AlignedBox3d(Eigen::Vector3d(c.x() - reach, c.y() - reach, c.z() + 0.008),
                                                 Eigen::Vector3d(c.x() + reach, c.y() + reach, c.z() + 0.35));
      to.support_z_m = c.z();
      trackers.push_back({p.name, std::make_unique<tracking::PartTracker>(model, rig.depth.intrinsics,
                                                                           rig.depth.workbench_from_device, to)});
    }
  }

  // Sensor thread.
  Queue<Arrived> frames(o.simulated_clock ? 4 : 2);
  std::thread sensor([&] {
    try {
      std::unique_ptr<FrameSource> source = o.make_source ? o.make_source()
                                                          : MakeSimDepthSource(rig, o.operator_hand, !o.simulated_clock);
      while (!stop) {
        std::optional<DepthFrame> f = source->NextDepth();
        if (!f) break;  // end of a replay
        frames.Push({std::move(*f), Clock::now()}, /*drop_oldest=*/!o.simulated_clock);
      }
    } catch (const std::exception& e) {
      std::lock_guard lock(error_mutex);
      sensor_error = e.what();
    }
    frames.Close();
  });

  // Tracking thread (wall clock only): the newest frame, when it is free.
  std::mutex track_mutex;
  std::condition_variable track_wake;
  std::optional<DepthFrame> track_frame;
  std::vector<double> tracking_thread_ms;
  std::thread tracking_thread;
  if (!o.simulated_clock && !trackers.empty()) {
    tracking_thread = std::thread([&] {
      while (true) {
        DepthFrame f;
        {
          std::unique_lock lock(track_mutex);
          track_wake.wait(lock, [&] { return stop || track_frame.has_value(); });
          if (stop) break;
          f = std::move(*track_frame);
          track_frame.reset();
        }
        const auto t0 = Clock::now();
        for (Tracked& t : trackers) {
          const tracking::PoseEstimate e = t.tracker->Update(f);
          session.OnTracking(t.name, e.valid, e.workbench_from_part, tracking::ToString(e.state), e.reason, wall());
        }
        tracking_thread_ms.push_back(1000.0 * Seconds(t0, Clock::now()));
      }
    });
  }

  // Processing thread.
  Queue<Snap> snaps(o.simulated_clock ? 8 : 1);
  std::vector<double> touch_ms, tracking_ms;
  int sensor_gaps = 0;
  double session_end_t = 0;
  std::thread processing([&] {
    int generation = -1;
    double next_render = 0;
    Clock::time_point newest_arrival = Clock::now();
    bool learning = true;
    session.SetLearning(true);
    auto push_snapshot = [&](double t, bool last) {
      snaps.Push({session.Snapshot(t), t, newest_arrival, Clock::now(), last}, /*drop_oldest=*/!o.simulated_clock);
    };
    while (!stop) {
      Arrived a;
      const bool got = frames.Pop(&a, o.simulated_clock ? -1.0 : 0.05);
      if (!got && frames.closed() && o.simulated_clock) break;
      const double now = o.simulated_clock ? (got ? a.frame.timestamp_s : next_render) : wall();
      if (got) {
        DepthFrame f = std::move(a.frame);
        f.timestamp_s = now;
        const auto t0 = Clock::now();
        newest_arrival = a.arrival;
        session.OnDepthFrame(now);
        if (learning) {
          if (detector.LearnBackground(f)) {
            learning = false;
            session.SetLearning(false);
          }
        } else {
          if (session.step_generation() != generation) {
            generation = session.step_generation();
            detector.SetRegions(session.Regions());
            detector.Reset();  // a finger still on the button just pressed must lift first
          }
          const auto events = detector.Process(f);
          session.OnTouch(events, detector.reports(), now);
        }
        const auto t1 = Clock::now();
        touch_ms.push_back(1000.0 * Seconds(t0, t1));
        if (!trackers.empty()) {
          if (o.simulated_clock) {
            // In step with the frames: the same result on any machine.
            for (Tracked& t : trackers) {
              const tracking::PoseEstimate e = t.tracker->Update(f);
              session.OnTracking(t.name, e.valid, e.workbench_from_part, tracking::ToString(e.state), e.reason, now);
            }
            tracking_ms.push_back(1000.0 * Seconds(t1, Clock::now()));
          } else {
            // The tracking thread takes the newest frame when it is free (a search takes ~0.2 s;
            // touches must not wait for it).
            std::lock_guard lock(track_mutex);
            track_frame = f;
            track_wake.notify_one();
          }
        }
      }
      const bool was_lost = session.sensor_lost();
      session.Tick(now);
      if (!was_lost && session.sensor_lost()) ++sensor_gaps;
      const bool done = session.finished() || now >= o.max_s;
      if (o.simulated_clock) {
        while (now >= next_render || done) {
          push_snapshot(std::min(next_render, now), done);
          next_render += 1.0 / o.render_fps;
          if (done) break;
        }
      } else {
        push_snapshot(now, done);
      }
      if (done) {
        session_end_t = now;
        break;
      }
    }
    snaps.Close();
  });

  // Render loop (this thread).
  std::vector<double> render_ms, latency_ms;
  int last_step = -1;
  double next_camera = 0;
  Snap snap;
  auto real_next = Clock::now();
  while (true) {
    bool got;
    if (o.simulated_clock) {
      got = snaps.Pop(&snap, -1.0);
      if (!got) break;
    } else {
      // Draw at the render rate from the newest snapshot; never wait for the sensor.
      std::this_thread::sleep_until(real_next);
      real_next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.render_fps));
      Snap newest;
      bool any = false;
      while (snaps.Pop(&newest, 0.0)) any = true, snap = newest;
      if (!any) {
        if (snaps.closed()) break;
        // No new state: draw the session as it is now (the status line ages).
        snap = {session.Snapshot(wall()), wall(), snap.reflects, Clock::now(), false};
      }
    }
    const auto t0 = Clock::now();
    const lesson::StepState& st = snap.state;
    if (!st.status.empty() && report.statuses.size() < 200 && std::find(report.statuses.begin(), report.statuses.end(), st.status) == report.statuses.end()) {
      report.statuses.push_back(st.status);
    }
    gfx::RenderTarget& target = renderer.Draw(composer.Compose(st), view);
    Image frame;
    if (o.window) {
      int fw = 0, fh = 0;
      platform->FramebufferSize(&fw, &fh);
      target.BlitToWindow(fw, fh);
      platform->SwapBuffers();
      platform->PollEvents();
      if (platform->ShouldClose()) stop = true;
    }
    if (!o.out_dir.empty() || camera_sim) frame = target.Read();
    if (projector_video.isOpened()) projector_video.write(ToBgr(frame));
    const auto done = Clock::now();
    render_ms.push_back(1000.0 * Seconds(t0, done));
    latency_ms.push_back(1000.0 * Seconds(snap.reflects, done));
    ++report.projector_frames;
    const bool new_step = st.step != last_step;
    if (camera_sim && (snap.t >= next_camera || new_step)) {
      const CameraShot shot = camera_sim->RenderCamera(frame, snap.t, static_cast<uint64_t>(report.camera_frames));
      cv::Mat half;
      cv::resize(ToBgr(shot.frame.image), half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
      camera_video.write(half);
      if (new_step) {
        const std::string name = o.out_dir + "/step_" + ZeroPadded(st.step + 1, 2) + "_" + lesson.steps[st.step].id;
        SavePng(name + "_camera.png", shot.frame.image);
      }
      ++report.camera_frames;
      if (snap.t >= next_camera) next_camera += 1.0 / o.camera_fps;
    }
    if (new_step) {
      if (!o.out_dir.empty()) {
        SavePng(o.out_dir + "/step_" + ZeroPadded(st.step + 1, 2) + "_" + lesson.steps[st.step].id + "_projector.png", frame);
      }
      if (o.progress) {
        std::printf("[%6.1f s] step %d/%zu  %s: %s\n", snap.t, st.step + 1, lesson.steps.size(),
                    lesson.steps[st.step].id.c_str(), lesson.steps[st.step].title.c_str());
        std::fflush(stdout);
      }
      last_step = st.step;
    }
    if (snap.last) break;
  }
  stop = true;
  frames.Close();
  snaps.Close();
  processing.join();
  sensor.join();
  {
    std::lock_guard lock(track_mutex);
    track_wake.notify_all();
  }
  if (tracking_thread.joinable()) tracking_thread.join();
  if (!o.simulated_clock) tracking_ms = tracking_thread_ms;
  {
    std::lock_guard lock(error_mutex);
    if (!sensor_error.empty() && !session.finished()) {
      log.Append("error", session_end_t, "{\"message\": \"sensor thread stopped\"}");
      throw InputError({rig.source, 0, 0, "depth"}, "the depth sensor stopped: " + sensor_error);
    }
  }
  report.finished = session.finished();
  report.session_s = session_end_t;
  report.visited = session.visited();
  report.touch_ms = Summarise(touch_ms);
  report.tracking_ms = Summarise(tracking_ms);
  report.render_ms = Summarise(render_ms);
  report.latency_ms = Summarise(latency_ms);
  report.sensor_gaps = sensor_gaps;
  report.simulated_clock = o.simulated_clock;
  report.cycle_times = CycleTimes(lesson, log.CurrentSession());
  if (o.progress) std::printf("%s\n", report.Summary(lesson).c_str());
  return report;
}

}  // namespace sar::session
