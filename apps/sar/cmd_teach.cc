// sar teach: run a lesson at the bench (docs/teaching.md). On the simulated rig a scripted
// operator presses the buttons, and the projector frames and a camera view are written to files.
#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "sar/core/error.h"
#include "sar/devices/devices.h"
#include "sar/lesson/compose.h"
#include "sar/lesson/lesson.h"
#include "sar/rig/projector_view.h"
#include "sar/session/runtime.h"
#include "sar/session/scripted_operator.h"

namespace sar::app {
namespace {

// SIGINT (Ctrl-C) and SIGTERM while a session runs: the session ends cleanly at its next frame.
std::atomic<int> g_signal{0};
extern "C" void OnStopSignal(int signal) { g_signal = signal; }

// Installs the handlers for as long as it lives.
class StopSignals {
 public:
  StopSignals() {
    g_signal = 0;
    previous_int_ = std::signal(SIGINT, OnStopSignal);
    previous_term_ = std::signal(SIGTERM, OnStopSignal);
  }
  ~StopSignals() {
    std::signal(SIGINT, previous_int_);
    std::signal(SIGTERM, previous_term_);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  static std::string Reason() {
    const int s = g_signal;
    return s == SIGINT ? "interrupted (SIGINT)" : s == SIGTERM ? "terminated (SIGTERM)" : "";
  }

 private:
  void (*previous_int_)(int) = SIG_DFL;
  void (*previous_term_)(int) = SIG_DFL;
};

class TeachCommand final : public Command {
 public:
  explicit TeachCommand(CLI::App& app) {
    cli =
        app.add_subcommand("teach", "Run an assembly lesson at the bench: projected steps, touch buttons, session log");
    cli->footer(
        "On the simulated rig (--rig sim) a scripted operator follows the lesson; the run is headless and\n"
        "writes OUT/projector.avi, OUT/camera.avi (the bench as a person there sees it), a PNG pair per step and\n"
        "OUT/session.jsonl. Run it again with the same log and it resumes where it stopped (--fresh: start over).\n"
        "Example: sar teach content/demo/lesson.yaml --rig sim");
    cli->add_option("lesson", lesson_path_, "Lesson file (lesson.yaml)")->required();
    cli->add_option("--rig", rig_, "Rig file, or 'sim' for the simulated rig")->capture_default_str();
    cli->add_option("-o,--out", out_, "Folder for the headless output and the log")->capture_default_str();
    cli->add_option("--log", log_path_, "Session log (default OUT/session.jsonl)");
    cli->add_flag("--fresh", fresh_, "Start at the first step even if the log shows an unfinished session");
    cli->add_option("--clock", clock_, "sim: time is the sensor's frame time (reproducible); real: the wall clock")
        ->check(CLI::IsMember({"auto", "sim", "real"}))
        ->capture_default_str();
    cli->add_option("--render-fps", render_fps_, "Projector frames per second")->capture_default_str();
    cli->add_option("--camera-fps", camera_fps_, "Simulated camera views per second (0: none)")->capture_default_str();
    cli->add_flag("--window",
                  window_,
                  "Show the projector image fullscreen on the rig's projector monitor (the default when the rig's "
                  "projector driver is 'window')");
    cli->add_flag("--headless", headless_, "Write the projector frames to OUT even on a rig with a projector window");
    cli->add_option("--serial", serial_, "The unit's serial number, kept in the log");
    cli->add_option("--operator", operator_, "Who builds the unit, kept in the log");
    cli->add_flag("--no-operator", no_operator_, "Simulated rig: no scripted operator (nobody touches anything)");
    cli->add_option("--max-s",
                    max_s_,
                    "Stop after this many seconds of session time (default: none on a real rig, 900 on the "
                    "simulated one)");
    cli->add_option("--outline-check",
                    outline_check_s_,
                    "Every this many seconds, measure from the camera how far each tracked part's projected outline "
                    "lands from its edges, and log it (0: off; simulated rig)")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
  }

  int Run() override {
    std::vector<lesson::Problem> problems;
    const lesson::Lesson lesson = lesson::LoadLesson(lesson_path_, &problems);
    const rig::Rig rig = devices::LoadCalibratedRig(rig_);
    const View projector = rig::ProjectorView(rig);
    if (!lesson::HasErrors(problems)) lesson::CheckLesson(lesson, &projector, &problems);
    for (const auto& p : problems) std::cerr << p.ToString() << "\n";
    if (lesson::HasErrors(problems)) {
      std::cerr << "sar teach: the lesson has errors; fix them first (sar author check " << lesson_path_ << ")\n";
      return 1;
    }

    session::SessionLog log(log_path_.empty() ? out_ + "/session.jsonl" : log_path_);
    int start = 0;
    if (!fresh_) {
      const int resume = session::ResumeStep(lesson, log.previous());
      if (resume >= 0) {
        start = resume;
        std::cout << "sar teach: resuming at step " << start + 1 << " (" << lesson.steps[start].id << ") from "
                  << log.path() << (log.repaired() ? " (its torn last line was cut off)" : "") << "\n";
      }
    }

    if (window_ && headless_) throw InputError({"", 0, 0, "--headless"}, "--window and --headless contradict");
    const bool window = window_ || (rig.projector.driver == "window" && !headless_);
    session::RuntimeOptions o;
    o.session.touch = session::RigTouchOptions(rig);
    const bool sim = rig.depth.driver == "sim";
    o.simulated_clock = clock_ == "auto" ? sim && !window : clock_ == "sim";
    if (o.simulated_clock && !sim)
      throw InputError({rig.source, 0, 0, "depth.driver"}, "--clock sim needs the simulated sensor");
    o.render_fps = render_fps_;
    o.camera_fps = camera_fps_;
    o.out_dir = window ? "" : out_;
    o.window = window;
    // A real bench runs until the lesson ends or the operator stops it; the twin has a cap.
    const double max_s = max_s_ > 0 ? max_s_ : sim ? 900 : 1e12;
    o.max_s = max_s;
    o.unit = {serial_, operator_};
    o.stop_request = [] { return StopSignals::Reason(); };
    o.outline_check.every_s = outline_check_s_;
    if (sim) {
      if (!no_operator_) {
        const session::OperatorPlan plan = session::PlanOperator(lesson, start, o.session.touch);
        o.operator_script = plan.script;
        o.max_s = std::min(max_s, plan.end_s + 5.0);
      }
    }
    std::cout << "sar teach: " << lesson.title << " (" << lesson.steps.size() << " steps) on " << rig.source
              << (o.simulated_clock ? ", simulated clock" : ", wall clock")
              << (o.operator_script.hand.empty() ? "" : ", scripted operator") << "\n";
    std::cout.flush();
    session::RuntimeReport report;
    {
      const StopSignals signals;
      report = session::RunSession(lesson, rig, log, start, o);
    }
    if (!o.out_dir.empty()) {
      std::cout << "sar teach: wrote " << out_ << "/projector.avi (" << report.projector_frames << " frames)"
                << (report.camera_frames
                        ? ", " + out_ + "/camera.avi (" + std::to_string(report.camera_frames) + " frames)"
                        : "")
                << ", step PNGs and " << log.path() << "\n";
    }
    if (report.aborted) {
      std::cout << "sar teach: stopped at step " << (report.visited.empty() ? std::string("?") : report.visited.back())
                << " (" << report.stopped_by << "); " << log.path()
                << " marks the unit aborted. Run the same command again to resume it (--fresh: start over).\n";
      return kExitIncomplete;
    }
    if (!report.stopped_by.empty()) {
      std::cerr << "sar: error: the session stopped: " << report.stopped_by << ". " << log.path()
                << " keeps every event; run the same command again to resume.\n";
      return kExitInputError;
    }
    return report.finished ? kExitOk : kExitIncomplete;
  }

  std::string lesson_path_, rig_ = "sim", out_ = "out/teach", log_path_, clock_ = "auto", serial_, operator_;
  double render_fps_ = 10, camera_fps_ = 1, max_s_ = 0, outline_check_s_ = 0;
  bool fresh_ = false, window_ = false, headless_ = false, no_operator_ = false;
};

}  // namespace

std::unique_ptr<Command> AddTeachCommand(CLI::App& app) { return std::make_unique<TeachCommand>(app); }

}  // namespace sar::app
