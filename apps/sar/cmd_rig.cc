// sar rig: set up a real bench's rig file. `init` lists the monitors, cameras and depth sensors
// of this machine and writes a starter rig.yaml with the chosen ones; `check` projects the
// workbench frame, a grid and buttons onto the calibrated bench and shows what touch sees
// (docs/real-bench.md).
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "commands.h"
#include "sar/core/error.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/lesson/bench_check.h"
#include "sar/lesson/lesson.h"
#include "sar/rig/projector_view.h"
#include "sar/rig/rig.h"
#include "sar/rig/starter.h"
#include "sar/sensing/discovery.h"
#include "sar/session/rig_check.h"
#include "sar/session/runtime.h"
#include "sar/session/scripted_operator.h"
#include "stop_signals.h"

namespace fs = std::filesystem;

namespace sar::app {
namespace {

class RigCommand final : public Command {
 public:
  explicit RigCommand(CLI::App& app) {
    cli = app.add_subcommand("rig", "Set up a real bench: find its devices and write a starter rig file");
    cli->require_subcommand(1);
    init_ = cli->add_subcommand("init",
                                "List the monitors, cameras and depth sensors of this machine, and write a starter "
                                "rig.yaml with the chosen ones (placeholders for what calibration measures)");
    init_->add_option("-o,--out", out_, "The rig file to write")->capture_default_str();
    init_->add_option("--monitor", monitor_, "The projector's monitor (index as listed; default: a non-primary one)");
    init_->add_option("--camera", camera_, "The camera (/dev/video<N>; default: the first capture device)");
    init_->add_option("--depth", depth_uri_, "The depth sensor's OpenNI2 URI (default: the first device)");
    init_->add_flag("--list", list_only_, "Only list the devices; write nothing");
    init_->add_flag("--force", force_, "Overwrite an existing rig file");

    check_ = cli->add_subcommand(
        "check",
        "Project the workbench origin, axes, a 10 mm grid, the depth sensor's view and rows of buttons onto the "
        "calibrated bench, with live touch debugging (points and state per button, on the projector and here)");
    check_->footer(
        "Lay a ruler on the bench: the grid's lines should meet it within a millimetre. Touch each button: it\n"
        "fills while you hold it and turns green when pressed. On the simulated rig (--rig sim) a scripted operator\n"
        "presses every button once and the run is headless: OUT/projector.png, OUT/camera.png, OUT/touch.csv.\n"
        "Esc or Q on the projector, or Ctrl-C, ends it.");
    check_->add_option("--rig", check_rig_, "Rig file, or 'sim' for the simulated rig")->capture_default_str();
    check_->add_option("--lesson", lesson_, "Check this lesson's buttons instead of the test rows");
    check_->add_option("-o,--out", check_out_, "Folder for the headless output")->capture_default_str();
    check_->add_option("--grid-mm", grid_mm_, "The grid's spacing")
        ->check(CLI::Range(1.0, 1000.0))
        ->capture_default_str();
    check_->add_option("--max-s", max_s_, "Stop after this many seconds (default: until Esc, Q or Ctrl-C)");
    check_->add_flag("--window",
                     window_,
                     "Show it fullscreen on the rig's projector monitor (default when the "
                     "projector driver is 'window')");
    check_->add_flag("--headless", headless_, "Write the output to OUT even on a rig with a projector window");
    check_->add_flag("--no-operator", no_operator_, "Simulated rig: no scripted operator (runs --max-s, default 10 s)");
  }

  int Run() override { return init_->parsed() ? Init() : Check(); }

 private:
  int Check() {
    if (window_ && headless_) throw InputError({"", 0, 0, "--headless"}, "--window and --headless contradict");
    const rig::Rig rig = devices::LoadCalibratedRig(check_rig_);
    const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
    session::RigCheckOptions o;
    o.buttons = lesson_.empty() ? lesson::BenchCheckButtonRows(projector, depth)
                                : lesson::LessonButtons(lesson::LoadLessonOrThrow(lesson_));
    if (o.buttons.empty()) {
      std::cout << "sar rig check: "
                << (lesson_.empty() ? "the projector and the depth sensor reach no common part "
                                      "of the bench: no buttons to test"
                                    : "the lesson has no buttons")
                << "\n";
    }
    o.picture.grid_mm = grid_mm_;
    const bool sim = rig.depth.driver == "sim";
    o.window = window_ || (rig.projector.driver == "window" && !headless_);
    o.simulated_clock = sim && !o.window;
    o.out_dir = o.window ? "" : check_out_;
    const bool scripted = sim && !no_operator_;
    if (scripted) {
      std::vector<std::pair<std::string, Eigen::Vector2d>> presses;
      for (const lesson::CheckButton& b : o.buttons) {
        presses.emplace_back(b.name, b.workbench_from_button.translation().head<2>());
      }
      o.operator_script = session::PlanPresses(presses, session::RigTouchOptions(rig)).script;
    }
    o.max_s = max_s_ > 0 ? max_s_ : sim && !scripted ? 10 : 0;
    o.stop_request = [] { return StopSignals::Reason(); };
    const StopSignals signals;
    if (!o.out_dir.empty()) std::cout << "sar rig check: writing " << o.out_dir << "/\n";
    const session::RigCheckReport report = session::RunRigCheck(rig, o);
    std::cout << report.Summary();
    if (report.failed) return kExitIncomplete;
    if (scripted && report.stopped_by == "the end of the operator's script") {
      for (size_t i = 0; i < o.buttons.size(); ++i) {
        if (report.buttons[i].presses != 1) {
          std::cout << "sar rig check: the scripted operator pressed every button once; '" << o.buttons[i].name
                    << "' read " << report.buttons[i].presses << " presses\n";
          return kExitIncomplete;
        }
      }
    }
    return kExitOk;
  }

  int Init() {
    if (!list_only_ && fs::exists(out_) && !force_) {
      throw InputError({out_, 0, 0, "--out"}, "exists already; give --force to overwrite it, or another --out");
    }
    rig::StarterRig s;
    ChooseMonitor(&s);
    ChooseCamera(&s);
    ChooseDepth(&s);
    if (list_only_) return kExitOk;

    const fs::path parent = fs::path(out_).parent_path();
    if (!parent.empty()) fs::create_directories(parent);
    const std::string tmp = out_ + ".tmp";
    {
      std::ofstream f(tmp);
      f << rig::StarterRigYaml(s);
      if (!f.good()) throw InputError({out_, 0, 0, "--out"}, "cannot write the rig file");
    }
    fs::rename(tmp, out_);
    rig::LoadRig(out_);  // it must load as written
    std::cout << "\nsar rig init: wrote " << out_ << ". Next, with the board printed (docs/calibration.md):\n"
              << "  sar calibrate capture --rig " << out_ << " -o calib/capture\n"
              << "  sar calibrate run calib/capture -o calib/calibration.yml\n"
              << "and add `calibration: calib/calibration.yml` to " << out_ << " (docs/real-bench.md).\n";
    return kExitOk;
  }

  static void Heading(const std::string& title, const std::string& key) {
    std::cout << "\n" << title << " (" << key << "):\n";
  }

  void ChooseMonitor(rig::StarterRig* s) const {
    std::string why;
    const std::vector<gfx::MonitorInfo> monitors = gfx::ListMonitors(&why);
    Heading("Monitors", "projector.monitor");
    int chosen = monitor_;
    if (chosen < 0 && !monitors.empty()) {
      chosen = monitors.size() == 1 ? 0 : -1;
      for (const auto& m : monitors)
        if (chosen < 0 && !m.primary) chosen = m.index;
    }
    if (monitor_ >= static_cast<int>(monitors.size()) && !monitors.empty()) {
      throw InputError({"", 0, 0, "--monitor"},
                       "monitor " + std::to_string(monitor_) + " does not exist (" + std::to_string(monitors.size()) +
                           " connected, numbered from 0)");
    }
    for (const auto& m : monitors) {
      std::cout << "  " << m.index << "  " << m.name << "  " << m.width << "x" << m.height << " @ " << m.refresh_hz
                << " Hz at (" << m.x << ", " << m.y << ")" << (m.primary ? "  primary" : "")
                << (m.index == chosen ? "   <- projector" : "") << "\n";
    }
    if (monitors.empty()) {
      std::cout << "  none: " << why << "\n";
      s->monitor = monitor_ >= 0 ? monitor_ : 1;
      s->projector_note = "No monitor was listed at `sar rig init` (" + why +
                          ").\nmonitor, width and height are placeholders: set them to the projector's output.";
      return;
    }
    const gfx::MonitorInfo& m = monitors[chosen];
    s->monitor = m.index;
    s->projector_width = m.width;
    s->projector_height = m.height;
    s->projector_note = "The projector: monitor " + std::to_string(m.index) + " '" + m.name + "', " +
                        std::to_string(m.width) + "x" + std::to_string(m.height) + " at `sar rig init`." +
                        (monitors.size() == 1 ? "\nIt is the only monitor: is the projector connected and on?" : "");
  }

  void ChooseCamera(rig::StarterRig* s) const {
    std::string why;
    const std::vector<CameraInfo> cameras = ListCameras(&why);
    Heading("Cameras", "camera.index");
    const CameraInfo* chosen = nullptr;
    for (const auto& c : cameras)
      if (!chosen && (camera_ < 0 || c.index == camera_)) chosen = &c;
    for (const auto& c : cameras) {
      std::cout << "  " << c.index << "  " << c.path << "  " << c.name << "  (" << c.bus << ")"
                << (&c == chosen ? "   <- camera" : "") << "\n";
      std::ostringstream modes;
      int shown = 0;
      for (const auto& m : c.modes) {
        if (shown++ < 8) modes << (shown > 1 ? ", " : "") << m.width << "x" << m.height << " " << m.format;
      }
      if (c.modes.size() > 8) modes << ", ... (" << c.modes.size() << " modes)";
      std::cout << "      modes: " << (c.modes.empty() ? "none listed" : modes.str()) << "\n";
    }
    if (cameras.empty()) std::cout << "  none: " << why << "\n";
    if (camera_ >= 0 && !chosen) {
      throw InputError({"", 0, 0, "--camera"}, "no capture device /dev/video" + std::to_string(camera_));
    }
    if (!chosen) {
      s->camera_index = 0;
      s->camera_note = "No camera was listed at `sar rig init` (" + why +
                       ").\nindex, width and height are placeholders: set them to the bench camera.";
      return;
    }
    s->camera_index = chosen->index;
    // Its largest mode: calibration and the outline check gain from resolution.
    const CameraInfo::Mode* best = nullptr;
    for (const auto& m : chosen->modes)
      if (!best || m.width * m.height > best->width * best->height) best = &m;
    if (best) s->camera_width = best->width, s->camera_height = best->height;
    s->camera_note = "The camera: " + chosen->path + " '" + chosen->name + "' on " + chosen->bus +
                     " at `sar rig init`.\nIts number can change when devices are replugged; the bus stays.";
  }

  void ChooseDepth(rig::StarterRig* s) const {
    std::string why;
    const std::vector<DepthSensorInfo> sensors = ListDepthSensors(&why);
    Heading("Depth sensors", "depth.uri");
    const DepthSensorInfo* chosen = nullptr;
    for (const auto& d : sensors)
      if (!chosen && (depth_uri_.empty() || d.uri == depth_uri_)) chosen = &d;
    for (const auto& d : sensors) {
      std::cout << "  " << d.uri << "  " << d.vendor << " " << d.name << "  " << d.intrinsics.width << "x"
                << d.intrinsics.height << " @ " << d.fps << " Hz, fx " << d.intrinsics.fx
                << (&d == chosen ? "   <- depth" : "") << "\n";
    }
    if (sensors.empty()) std::cout << "  none: " << why << "\n";
    if (!depth_uri_.empty() && !chosen) {
      throw InputError({"", 0, 0, "--depth"}, "no OpenNI2 device with URI '" + depth_uri_ + "'");
    }
    if (!chosen) {
      s->depth_uri = depth_uri_;
      s->depth_note = "No depth sensor was listed at `sar rig init` (" + why +
                      ").\nThe intrinsics are an Xtion's / Kinect v1's; plug the sensor in and run init again.";
      return;
    }
    s->depth_uri = chosen->uri;
    if (chosen->intrinsics.width > 0) s->depth_intrinsics = chosen->intrinsics;
    if (chosen->fps > 0) s->depth_fps = chosen->fps;
    s->depth_note = "The depth sensor: " + chosen->vendor + " " + chosen->name + " at `sar rig init`.";
  }

  CLI::App* init_ = nullptr;
  std::string out_ = "rig.yaml", depth_uri_;
  int monitor_ = -1, camera_ = -1;
  bool list_only_ = false, force_ = false;
  CLI::App* check_ = nullptr;
  std::string check_rig_ = "sim", lesson_, check_out_ = "out/rig_check";
  double grid_mm_ = 10, max_s_ = 0;
  bool window_ = false, headless_ = false, no_operator_ = false;
};

}  // namespace

std::unique_ptr<Command> AddRigCommand(CLI::App& app) { return std::make_unique<RigCommand>(app); }

}  // namespace sar::app
