// sar teach: run a lesson at the bench (docs/teaching.md). On the simulated rig a scripted
// operator presses the buttons, and the projector frames and a camera view are written to files.
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include "commands.h"
#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/devices/devices.h"
#include "sar/lesson/compose.h"
#include "sar/lesson/lesson.h"
#include "sar/rig/projector_view.h"
#include "sar/session/runtime.h"
#include "sar/session/scripted_operator.h"
#include "stop_signals.h"

namespace sar::app {
namespace {

// Waits until stdin has a line to read (true) or a stop signal came (false).
bool WaitForLine() {
  while (StopSignals::Reason().empty()) {
    if (std::cin.rdbuf()->in_avail() > 0) return true;
    pollfd p{0, POLLIN, 0};
    if (poll(&p, 1, 200) > 0) return true;  // a line, or the end of stdin
  }
  return false;
}

// The digits at the end of a serial ("SN-0041" -> "0041"), or "" when there are none.
std::string TrailingNumber(const std::string& serial) {
  size_t i = serial.size();
  while (i > 0 && std::isdigit(static_cast<unsigned char>(serial[i - 1]))) --i;
  return serial.substr(i);
}

// The next unit's serial: the trailing number plus one, as wide as before ("SN-0099" -> "SN-0100");
// a serial without one (a resumed unit's, from a scanner) gets "-2".
std::string NextSerial(const std::string& serial) {
  const std::string digits = TrailingNumber(serial);
  if (digits.empty() || digits.size() > 18) return serial + "-2";
  std::string next = std::to_string(std::stoull(digits) + 1);
  if (next.size() < digits.size()) next.insert(0, digits.size() - next.size(), '0');
  return serial.substr(0, serial.size() - digits.size()) + next;
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

// Headless output of one unit of a continuous run: OUT/unit_0003_SN-0043, the unit's number in
// the log and its serial (made safe for a file name); a run that resumes it writes beside the
// first run's files, in OUT/unit_0003_SN-0043_run2.
std::string UnitFolder(const std::string& out, int unit, const std::string& serial) {
  char n[16];
  std::snprintf(n, sizeof n, "unit_%04d", unit);
  std::string name = out + "/" + n;
  if (!serial.empty()) {
    name += "_";
    for (const char c : serial) name += std::isalnum(static_cast<unsigned char>(c)) || c == '-' ? c : '_';
  }
  std::string folder = name;
  for (int run = 2; std::filesystem::exists(folder); ++run) folder = name + "_run" + std::to_string(run);
  return folder;
}

// A simulated bench the lesson was not made for (a lesson drafted from CAD, say) is stocked from
// the lesson, as an engineer lays out a bench for it: its bins where the layout has them, the
// parts that stand on the bench (the base part) where the lesson says, and the parts it puts on
// in their bins, side by side along the bin's width, each the way up it is assembled. A part
// without a bin lies at the front of the bench. Nothing of the twin reaches the runtime: it still
// knows the bench only through its sensors. Returns how many parts were stocked (0: the twin's
// own bench is kept, as for the demo lesson, whose parts it has).
int StockTwinFromLesson(const lesson::Lesson& lesson, rig::Rig* rig) {
  bool missing = false;
  for (const lesson::Part& p : lesson.parts) {
    if (p.mesh.empty()) continue;
    const bool has = std::any_of(
        rig->scene.parts.begin(), rig->scene.parts.end(), [&](const rig::SimPart& s) { return s.name == p.name; });
    missing = missing || !has;
  }
  if (!missing) return 0;
  rig::SimScene& scene = rig->scene;
  scene.parts.clear();
  scene.bins.clear();
  for (const lesson::Bin& b : lesson.bins) {
    rig::SimBin bin;
    bin.name = b.name;
    bin.workbench_from_bin = b.placement.workbench_from_panel;
    bin.size_m = {b.placement.size_mm.x() / 1000, b.placement.size_mm.y() / 1000, b.height_mm / 1000};
    scene.bins.push_back(bin);
  }
  std::map<std::string, int> in_bin, placed_in_bin;
  for (const lesson::Part& p : lesson.parts)
    if (!p.mesh.empty() && !p.bin.empty()) ++in_bin[p.bin];
  int loose = 0;
  for (const lesson::Part& p : lesson.parts) {
    if (p.mesh.empty()) continue;
    rig::SimPart s;
    s.name = p.name;
    s.mesh = p.mesh;
    s.scale = p.scale;
    const Mesh mesh = LoadMesh(p.mesh);
    if (!mesh.materials.empty()) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const MeshMaterial& m : mesh.materials) c += m.base_color.head<3>().cast<double>();
      s.albedo = (c / static_cast<double>(mesh.materials.size())).cwiseMax(0.15).cwiseMin(0.85);
    }
    // The way up it goes on: the bench's turn of the part where the lesson has it.
    const Pose upright(p.workbench_from_part.rotation(), Eigen::Vector3d::Zero());
    const auto bin =
        std::find_if(lesson.bins.begin(), lesson.bins.end(), [&](const lesson::Bin& b) { return b.name == p.bin; });
    if (!p.assembled) {
      s.workbench_from_object = p.workbench_from_part;  // stands where the lesson has it (the fixture)
    } else if (bin != lesson.bins.end()) {
      const int n = in_bin[p.bin], k = placed_in_bin[p.bin]++;
      const double width = bin->placement.size_mm.x() / 1000;
      s.in_bin = p.bin;
      s.workbench_from_object = Pose(upright.rotation(), {(k - (n - 1) / 2.0) * width / n, 0, 0});
    } else {
      // On the bench at the front, lowest point on it, side by side.
      const Eigen::AlignedBox3f box = mesh.Bounds();
      Eigen::AlignedBox3d turned;
      for (int c = 0; c < 8; ++c)
        turned.extend(upright * (box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>() * p.scale));
      const Eigen::Vector3d at(-0.25 + 0.12 * loose++, -0.12, 0);
      s.workbench_from_object =
          Pose(upright.rotation(), at - Eigen::Vector3d(turned.center().x(), turned.center().y(), turned.min().z()));
    }
    scene.parts.push_back(s);
  }
  return static_cast<int>(scene.parts.size());
}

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
    cli->add_option("--serial",
                    serial_,
                    "The unit's serial number, kept in the log; with --continuous its trailing number counts up "
                    "(SN-0041, SN-0042, ...)");
    cli->add_flag("--continuous",
                  continuous_,
                  "Run unit after unit, each a fresh pass through the lesson, until stopped (Esc, Q, Ctrl-C), "
                  "--units are done or the serials on stdin end");
    cli->add_option("--units", units_, "With --continuous: stop after this many units (0: no limit)")
        ->check(CLI::NonNegativeNumber);
    cli->add_flag("--serial-stdin",
                  serial_stdin_,
                  "With --continuous: read each unit's serial from stdin, one line per unit (a barcode scanner "
                  "types one); the end of stdin ends the run");
    cli->add_flag("--no-tracking", no_tracking_, "Do not track the lesson's parts: their content stays at the fixture");
    cli->add_option("--operator", operator_, "Who builds the unit, kept in the log");
    cli->add_flag("--no-operator", no_operator_, "Simulated rig: no scripted operator (nobody touches anything)");
    cli->add_option("--mistakes",
                    mistakes_path_,
                    "Simulated rig: the scripted operator's planned mistakes, each put right once shown (a scenario "
                    "file, docs/verification.md; content/demo/mistakes.yaml)")
        ->check(CLI::ExistingFile);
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
    rig::Rig rig = devices::LoadCalibratedRig(rig_);
    if (rig.depth.driver == "sim" && !lesson::HasErrors(problems)) {
      if (const int n = StockTwinFromLesson(lesson, &rig))
        std::cout << "sar teach: the simulated bench is laid out for the lesson: " << n << " parts, "
                  << rig.scene.bins.size() << " bins (it has none of the lesson's parts of its own)\n";
    }
    std::vector<session::Mistake> mistakes;
    if (!mistakes_path_.empty()) {
      if (rig.depth.driver != "sim")
        throw InputError({mistakes_path_, 0, 0, ""}, "--mistakes is for the simulated rig's scripted operator");
      mistakes = session::LoadMistakes(mistakes_path_, lesson);
    }
    const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
    if (!lesson::HasErrors(problems)) lesson::CheckLesson(lesson, {&projector, &depth}, &problems);
    for (const auto& p : problems) std::cerr << p.ToString() << "\n";
    if (lesson::HasErrors(problems)) {
      std::cerr << "sar teach: the lesson has errors; fix them first (sar author check " << lesson_path_ << ")\n";
      return 1;
    }

    session::SessionLog log(log_path_.empty() ? out_ + "/session.jsonl" : log_path_);
    int start = 0;
    bool resuming = false;
    if (!fresh_) {
      const int resume = session::ResumeStep(lesson, log.previous());
      if (resume >= 0) {
        start = resume;
        resuming = true;
        std::cout << "sar teach: resuming at step " << start + 1 << " (" << lesson.steps[start].id << ") from "
                  << log.path() << (log.repaired() ? " (its torn last line was cut off)" : "") << "\n";
      }
    }

    if (window_ && headless_) throw InputError({"", 0, 0, "--headless"}, "--window and --headless contradict");
    if (!continuous_ && (units_ > 0 || serial_stdin_))
      throw InputError({"", 0, 0, units_ > 0 ? "--units" : "--serial-stdin"}, "needs --continuous");
    if (serial_stdin_ && !serial_.empty())
      throw InputError({"", 0, 0, "--serial"}, "--serial and --serial-stdin contradict");
    if (continuous_ && !serial_.empty() && TrailingNumber(serial_).empty())
      throw InputError({"", 0, 0, "--serial"},
                       "'" + serial_ + "' has no trailing number to count the units up with (e.g. SN-0001)");
    const bool window = window_ || (rig.projector.driver == "window" && !headless_);
    const bool sim = rig.depth.driver == "sim";
    session::RuntimeOptions o;
    o.session.touch = session::RigTouchOptions(rig);
    o.simulated_clock = clock_ == "auto" ? sim && !window : clock_ == "sim";
    if (o.simulated_clock && !sim)
      throw InputError({rig.source, 0, 0, "depth.driver"}, "--clock sim needs the simulated sensor");
    o.render_fps = render_fps_;
    o.camera_fps = camera_fps_;
    o.window = window;
    o.track_parts = !no_tracking_;
    o.outline_check.every_s = outline_check_s_;
    o.stop_request = [] { return StopSignals::Reason(); };
    // A real bench runs until the lesson ends or the operator stops it; the twin has a cap.
    const double max_s = max_s_ > 0 ? max_s_ : sim ? 900 : 1e12;
    std::cout << "sar teach: " << lesson.title << " (" << lesson.steps.size() << " steps) on " << rig.source
              << (o.simulated_clock ? ", simulated clock" : ", wall clock")
              << (sim && !no_operator_ ? ", scripted operator" : "") << (continuous_ ? ", unit after unit" : "")
              << "\n";
    std::cout.flush();

    // A resumed unit keeps the serial its run started with.
    std::string serial = serial_;
    const std::string resumed_serial = resuming ? session::UnitSerial(log.CurrentSession()) : "";
    if (!resumed_serial.empty()) serial = resumed_serial;
    if (continuous_ && serial.empty() && !serial_stdin_) serial = "0001";
    // Units are numbered in the log: the first of this run is the resumed one, or the next.
    const int logged_units = session::CountUnits(log.previous());
    const StopSignals signals;
    for (int unit = 1;; ++unit) {
      const int number = resuming ? logged_units + unit - 1 : logged_units + unit;
      if (serial_stdin_ && !(unit == 1 && !resumed_serial.empty())) {
        if (isatty(0)) std::cout << "sar teach: the serial of unit " << number << " (scan or type it): " << std::flush;
        if (!WaitForLine() || !std::getline(std::cin, serial)) {
          if (!StopSignals::Reason().empty()) {
            std::cout << "\nsar teach: " << StopSignals::Reason() << " before unit " << number << "; " << unit - 1
                      << " units done in this run\n";
            return kExitIncomplete;
          }
          std::cout << "sar teach: no more serials on stdin; " << unit - 1 << " units done in this run\n";
          return kExitOk;
        }
        serial = Trim(serial);
      }
      o.unit = {serial, operator_};
      o.out_dir = window ? "" : continuous_ ? UnitFolder(out_, number, serial) : out_;
      o.max_s = max_s;
      o.operator_script = {};
      if (sim && !no_operator_) {
        session::OperatorOptions oo;
        oo.evidence_judged = o.track_parts;  // without the depth sensor's parts, the operator overrides
        const session::OperatorPlan plan = session::PlanOperator(lesson, start, o.session.touch, oo, mistakes);
        o.operator_script = plan.script;
        o.max_s = std::min(max_s, plan.end_s + 5.0);
      }
      if (continuous_)
        std::cout << "sar teach: unit " << number << (serial.empty() ? "" : " (" + serial + ")")
                  << (start > 0 ? ", resumed at step " + std::to_string(start + 1) : "") << "\n";
      const session::RuntimeReport report = session::RunSession(lesson, rig, log, start, o);
      if (!o.out_dir.empty()) {
        std::cout << "sar teach: wrote " << o.out_dir << "/projector.avi (" << report.projector_frames << " frames)"
                  << (report.camera_frames
                          ? ", " + o.out_dir + "/camera.avi (" + std::to_string(report.camera_frames) + " frames)"
                          : "")
                  << ", step PNGs and " << log.path() << "\n";
      }
      if (report.aborted) {
        std::cout << "sar teach: stopped at step "
                  << (report.visited.empty() ? std::string("?") : report.visited.back()) << " (" << report.stopped_by
                  << "); " << log.path()
                  << " marks the unit aborted. Run the same command again to resume it (--fresh: start over).\n";
        return kExitIncomplete;
      }
      if (!report.stopped_by.empty()) {
        std::cerr << "sar: error: the session stopped: " << report.stopped_by << ". " << log.path()
                  << " keeps every event; run the same command again to resume.\n";
        return kExitInputError;
      }
      if (!continuous_) return report.finished ? kExitOk : kExitIncomplete;
      if (!report.finished) {
        std::cerr << "sar teach: unit " << number << " did not complete in " << report.session_s
                  << " s (--max-s); the run stops here\n";
        return kExitIncomplete;
      }
      if (units_ > 0 && unit >= units_) {
        std::cout << "sar teach: " << unit << " units done in this run\n";
        return kExitOk;
      }
      if (!StopSignals::Reason().empty()) {
        std::cout << "sar teach: " << StopSignals::Reason() << " after unit " << number << "; " << unit
                  << " units done in this run\n";
        return kExitIncomplete;
      }
      start = 0;
      if (!serial_stdin_) serial = NextSerial(serial);
    }
  }

  std::string lesson_path_, rig_ = "sim", out_ = "out/teach", log_path_, clock_ = "auto", serial_, operator_,
                            mistakes_path_;
  double render_fps_ = 10, camera_fps_ = 1, max_s_ = 0, outline_check_s_ = 0;
  int units_ = 0;
  bool fresh_ = false, window_ = false, headless_ = false, no_operator_ = false, continuous_ = false,
       serial_stdin_ = false, no_tracking_ = false;
};

}  // namespace

std::unique_ptr<Command> AddTeachCommand(CLI::App& app) { return std::make_unique<TeachCommand>(app); }

}  // namespace sar::app
