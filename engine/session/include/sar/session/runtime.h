#pragma once
// The session runtime behind `sar teach` (docs/teaching.md): three threads.
//   sensor thread:      depth frames from the rig's sensor (simulated, replayed or OpenNI2)
//   processing thread:  touch detection -> TeachingSession (events, log)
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

#include "sar/lesson/lesson.h"
#include "sar/sensing/frames.h"
#include "sar/session/scripted_operator.h"
#include "sar/session/session.h"
#include "sar/sim/rig.h"

namespace sar::session {

struct RuntimeOptions {
  bool simulated_clock = true;   ///< time = sensor frame time (headless sim runs); false: the wall clock
  double render_fps = 10;        ///< projector frames per second (headless output and window)
  double camera_fps = 1;         ///< simulated rig only: camera views of the lit bench per second (0: none)
  std::string out_dir;           ///< headless output: projector.avi, camera.avi, step PNGs ("" = none)
  bool window = false;           ///< show the projector image fullscreen on the rig's monitor
  double max_s = 900;            ///< stop after this long (session time) even if not finished
  bool progress = true;          ///< print a line per step and the summary
  SessionOptions session;
  /// Makes the depth source, on the sensor thread (a simulated sensor needs its own GL context
  /// there). Default: from the rig (sim: the simulator with `operator_hand`; replay; openni2).
  std::function<std::unique_ptr<FrameSource>()> make_source;
  std::vector<HandKeyframe> operator_hand;  ///< the scripted operator's fingertip (simulated rig)
  bool track_parts = true;       ///< track the lesson's parts with the depth sensor (their content follows them)
  std::string model_cache_dir = "out/model_cache";  ///< prepared part models
};

struct Stats {
  double median = 0, p95 = 0, max = 0;
  size_t count = 0;
};

struct RuntimeReport {
  bool finished = false;
  double session_s = 0;
  int projector_frames = 0, camera_frames = 0;
  std::vector<std::string> visited;
  Stats touch_ms;          ///< touch detection + session update per depth frame
  Stats tracking_ms;       ///< part tracking per depth frame (all parts)
  Stats render_ms;         ///< compose + render (+ read back) per projector frame
  Stats latency_ms;        ///< depth frame arrival -> the projector frame that reflects it is done
  int sensor_gaps = 0;     ///< times the sensor was reported lost
  bool simulated_clock = true;
  std::vector<std::string> statuses;  ///< every distinct status line the projector showed
  std::vector<StepTime> cycle_times;
  std::string Summary(const lesson::Lesson& lesson) const;
};

/// Runs a session to its end (or max_s). Throws InputError for a rig or output it cannot use.
RuntimeReport RunSession(const lesson::Lesson& lesson, const Rig& rig, SessionLog& log, int start_step,
                         const RuntimeOptions& options);

/// The simulated rig's depth sensor as a FrameSource that owns its GL context and simulator
/// (create it on the thread that reads it). Frames come at the sensor's rate in sensor time;
/// with `pace_real_time` each frame waits until its time on the wall clock.
std::unique_ptr<FrameSource> MakeSimDepthSource(const Rig& rig, std::vector<HandKeyframe> hand, bool pace_real_time);

}  // namespace sar::session
