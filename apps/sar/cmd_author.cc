// sar author: check a lesson before it reaches the bench, and preview every step's projector
// image without hardware (docs/lessons.md).
#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "commands.h"
#include "sar/assets/cad.h"
#include "sar/assets/image.h"
#include "sar/author/draft.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/lesson/compose.h"
#include "sar/lesson/lesson.h"
#include "sar/lesson/top_view.h"
#include "sar/rig/projector_view.h"
#include "sar/rig/rig.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/tracking.h"

namespace fs = std::filesystem;

namespace sar::app {
namespace {

// Everything a step's preview depends on, with the modification times of its files: a step is
// re-rendered in --watch mode when this changes.
std::string StepSignature(const lesson::Lesson& l, const lesson::Step& s) {
  std::ostringstream os;
  auto file = [&](const std::string& p) {
    std::error_code ec;
    const auto t = fs::last_write_time(p, ec);
    os << p << '@' << (ec ? 0 : t.time_since_epoch().count()) << ';';
  };
  for (const auto& p : l.panels)
    os << p.name << p.placement.workbench_from_panel.Matrix() << p.placement.size_mm << p.text_mm << p.title_mm
       << p.color << p.background;
  for (const auto& b : l.buttons)
    os << b.name << b.placement.workbench_from_panel.Matrix() << b.placement.size_mm << b.label << b.color;
  for (const auto& p : l.parts) os << p.name << p.workbench_from_part.Matrix(), file(p.mesh);  // "" for a frame
  os << l.font << l.title_font << s.id << '\n' << s.title << '\n' << s.text << '\n';
  for (const auto& i : s.images) file(i.path);
  if (s.video) os << s.video->in_s << s.video->out_s, file(s.video->file);
  for (const auto& m : s.models)
    os << m.relative_to << m.parent_from_model.Matrix() << m.scale << m.shading << m.color << m.blink_hz, file(m.mesh);
  for (const auto& h : s.highlights)
    os << static_cast<int>(h.kind) << h.relative_to << h.parent_from_highlight.Matrix() << h.size_mm << h.from << h.to
       << h.color;
  for (const auto& b : s.buttons) os << b << ',';
  return os.str();
}

void PrintProblems(const std::vector<lesson::Problem>& problems, bool json) {
  if (json) {
    std::cout << lesson::ProblemsToJson(problems) << "\n";
    return;
  }
  for (const auto& p : problems) std::cerr << p.ToString() << "\n";
}

class AuthorCommand final : public Command {
 public:
  explicit AuthorCommand(CLI::App& app) {
    cli = app.add_subcommand("author", "Draft, check and preview assembly lessons (lesson.yaml)");
    cli->require_subcommand(1);
    new_ = cli->add_subcommand(
        "new", "Draft a lesson from a STEP or IGES assembly: one step per part, bottom-up (docs/cad.md)");
    new_->add_option("--from", from_, "The CAD file (.step, .stp, .iges, .igs)")->required();
    new_->add_option("-o,--out", out_, "The lesson's folder to write (lesson.yaml, parts/, outlines/, images/)")
        ->required();
    new_->add_option("--unit", unit_, "The file's true length unit when it says a wrong one (mm, cm, m, inch, ...)");
    new_->add_option("--deviation-mm", deviation_mm_, "Largest distance of the meshes from the true surfaces")
        ->check(CLI::Range(0.001, 50.0))
        ->capture_default_str();
    new_->add_flag("--subassemblies", subassemblies_, "One step per sub-assembly of the top level, not per part");
    new_->add_option("--base", base_, "The part the fixture holds (name or path in the tree; default: the largest)");
    new_->add_option("--up", up_, "The assembly's up axis in the CAD frame: x, y, z, -x, -y, -z")
        ->capture_default_str();
    new_->add_flag("--force", force_, "Write into a folder that already holds a lesson.yaml");
    new_->add_option("--platform", platform_, "auto, egl or osmesa (the step pictures)")->capture_default_str();
    check_ =
        cli->add_subcommand("check", "Check a lesson: every problem with file:line:column and key; exit 1 on errors");
    check_->add_option("lesson", lesson_, "Lesson file")->required();
    check_->add_option(
        "--rig", rig_, "Also check placement and legibility on this rig's projector ('sim': the default)");
    check_->add_flag("--json", json_, "Print the problems as JSON on stdout");
    preview_ = cli->add_subcommand("preview", "Render every step's projector image (and a contact sheet) to PNGs");
    preview_->add_option("lesson", lesson_, "Lesson file")->required();
    preview_->add_option("--rig", rig_, "Rig whose projector to render from (default: sim, the embedded rig)");
    preview_->add_option("-o,--out", out_, "Folder to write")->capture_default_str();
    preview_->add_option("--step", only_step_, "Only this step (id)");
    preview_->add_option("--time", time_s_, "Seconds into each step (video frame, blinking)")->capture_default_str();
    preview_->add_flag("--camera", camera_, "Also render the rig camera's view of the lit bench (simulated rig)");
    preview_->add_flag("--top",
                       top_,
                       "Also draw each step from above (step_NN_<id>_top.png): a mm grid, the projector's and depth "
                       "sensor's coverage, the parts at their fixture poses, and what the rig cannot show or see");
    preview_->add_option("--top-px-per-mm", top_px_per_mm_, "With --top: pixels per millimetre on the bench")
        ->check(CLI::Range(0.1, 10.0))
        ->capture_default_str();
    preview_->add_flag("--watch", watch_, "Keep running; re-render a step when the lesson or one of its files changes");
    preview_->add_option("--watch-for", watch_for_s_, "With --watch: stop after this many seconds (0: never)")
        ->capture_default_str();
    preview_->add_option("--platform", platform_, "auto, egl or osmesa")->capture_default_str();
  }

  int Run() override {
    if (new_->parsed()) return New();
    return check_->parsed() ? Check() : Preview();
  }

 private:
  int New() {
    if (!force_ && fs::exists(out_ + "/lesson.yaml"))
      throw InputError({out_ + "/lesson.yaml", 0, 0, "--out"},
                       "a lesson is already there: give another folder, or --force to replace it");
    CadOptions cad;
    cad.deviation_mm = deviation_mm_;
    if (!unit_.empty()) {
      cad.unit_m = CadUnitMetres(unit_);
      if (cad.unit_m <= 0)
        throw InputError({"", 0, 0, "--unit"}, "not a length unit: '" + unit_ + "' (mm, cm, m, inch)");
    }
    std::cout << "sar author: reading " << from_ << "\n" << std::flush;
    const CadAssembly a = LoadCad(from_, cad);
    std::cout << "sar author: " << a.format << ", unit " << a.unit << ", " << a.Leaves().size() << " part(s), "
              << a.TriangleCount() << " triangles at " << deviation_mm_ << " mm"
              << (a.from_cache ? " (cached)"
                               : " (read " + Fixed(a.read_s, 2) + " s, tessellated " + Fixed(a.mesh_s, 2) + " s)")
              << "\n";
    author::DraftOptions options;
    options.out_dir = out_;
    options.subassemblies = subassemblies_;
    options.base = base_;
    options.up = up_;
    auto platform = gfx::CreatePlatform({gfx::ParsePlatformKind(platform_)});
    SceneRenderer renderer(*platform);
    const author::Draft draft = author::DraftLesson(a, options, &renderer);
    for (size_t i = 0; i < draft.parts.size(); ++i)
      std::cout << "  step " << i + 1 << ": " << draft.parts[i].name << " (" << draft.parts[i].path << ")"
                << (i == 0                       ? ", in the fixture"
                    : draft.parts[i].bin.empty() ? ""
                                                 : ", from the " + draft.parts[i].bin + " bin")
                << "\n";
    for (const std::string& n : draft.notes) std::cout << "sar author: note: " << n << "\n";
    // The draft is checked as `sar author check --rig sim` would.
    std::vector<lesson::Problem> problems;
    const lesson::Lesson l = lesson::LoadLesson(draft.lesson, &problems);
    if (!lesson::HasErrors(problems)) {
      const rig::Rig rig = devices::LoadCalibratedRig("sim");
      const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
      lesson::CheckLesson(l, {&projector, &depth}, &problems);
    }
    PrintProblems(problems, false);
    std::cout << "sar author: wrote " << draft.lesson << " (" << l.steps.size() << " steps); next:\n"
              << "  sar author preview " << draft.lesson << " --rig sim --out " << out_ << "/preview\n"
              << "  sar teach " << draft.lesson << " --rig sim\n";
    return lesson::HasErrors(problems) ? 1 : 0;
  }

  int Check() {
    std::vector<lesson::Problem> problems;
    const lesson::Lesson l = lesson::LoadLesson(lesson_, &problems);
    if (!lesson::HasErrors(problems)) {
      std::optional<View> projector, depth;
      if (!rig_.empty()) {
        const rig::Rig rig = devices::LoadCalibratedRig(rig_);
        projector = rig::ProjectorView(rig);
        depth = rig::DepthView(rig);
      }
      lesson::CheckLesson(l, {projector ? &*projector : nullptr, depth ? &*depth : nullptr}, &problems);
      // The parts' tracker options, as the session will read them (the lesson module does not
      // know the tracker's keys).
      for (const lesson::Part& p : l.parts) {
        if (!p.tracking) continue;
        try {
          tracking::LoadTrackerOptions(*p.tracking);
        } catch (const InputError& e) {
          problems.push_back({lesson::Problem::Severity::kError, e.where(), e.message()});
        }
      }
    }
    PrintProblems(problems, json_);
    const bool bad = lesson::HasErrors(problems);
    if (!json_) {
      std::cerr << lesson_ << ": " << (bad ? "FAILED" : "ok") << " (" << l.steps.size() << " steps, " << problems.size()
                << " problem(s)" << (rig_.empty() ? "; give --rig to check placement" : "") << ")\n";
    }
    return bad ? 1 : 0;
  }

  int Preview() {
    const rig::Rig rig = devices::LoadCalibratedRig(rig_.empty() ? "sim" : rig_);
    const View view = rig::ProjectorView(rig), depth = rig::DepthView(rig);
    auto platform = gfx::CreatePlatform({gfx::ParsePlatformKind(platform_)});
    SceneRenderer renderer(*platform);
    std::unique_ptr<sim::Simulator> sim;
    if (camera_) sim = std::make_unique<sim::Simulator>(rig, *platform);
    MakeFolder(out_, "--out");

    std::map<std::string, std::string> signatures;  // step id -> signature of the last render
    const auto start = std::chrono::steady_clock::now();
    bool first = true;
    while (true) {
      std::vector<lesson::Problem> problems;
      lesson::Lesson l = lesson::LoadLesson(lesson_, &problems);
      if (!lesson::HasErrors(problems)) lesson::CheckLesson(l, {&view, &depth}, &problems);
      if (lesson::HasErrors(problems)) {
        PrintProblems(problems, false);
        if (!watch_) return 1;
        std::cerr << "sar author: waiting for the lesson to be fixed...\n";
      } else {
        if (first) PrintProblems(problems, false);  // warnings
        if (!only_step_.empty() && l.StepIndex(only_step_) < 0) {
          throw InputError({lesson_, 0, 0, "--step"}, "no step with id '" + only_step_ + "'");
        }
        RenderChanged(l, {&view, &depth}, renderer, sim.get(), &signatures);
      }
      first = false;
      if (!watch_) return 0;
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (watch_for_s_ > 0 && elapsed >= watch_for_s_) return 0;
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
    }
  }

  void RenderChanged(const lesson::Lesson& l,
                     const lesson::BenchViews& views,
                     SceneRenderer& renderer,
                     sim::Simulator* sim,
                     std::map<std::string, std::string>* signatures) {
    const View& view = *views.projector;
    lesson::LessonComposer composer(l, view);
    std::vector<Image> previews;
    std::vector<std::string> labels;
    bool any = false;
    for (size_t i = 0; i < l.steps.size(); ++i) {
      const lesson::Step& s = l.steps[i];
      if (!only_step_.empty() && s.id != only_step_) continue;
      const std::string name = out_ + "/step_" + ZeroPadded(i + 1, 2) + "_" + s.id;
      const std::string sig = StepSignature(l, s);
      const bool changed = (*signatures)[s.id] != sig;
      Image img;
      if (changed) {
        lesson::StepState state;
        state.step = static_cast<int>(i);
        state.now_s = 0;  // blinking content in its visible phase
        if (s.video) {
          state.video_s = s.video->in_s + time_s_;
          state.video_playing = s.video->autoplay;
        }
        img = renderer.Render(composer.Compose(state), view);
        SavePng(name + ".png", img);
        if (sim) SavePng(name + "_camera.png", sim->RenderCamera(img, 0.0, i).frame.image);
        if (top_) {
          lesson::TopViewOptions options;
          options.px_per_mm = top_px_per_mm_;
          lesson::TopViewReport report;
          SavePng(name + "_top.png", lesson::RenderTopView(composer, l, state, views, renderer, options, &report));
          for (const std::string& m : report.marked) std::cout << "sar author: step '" << s.id << "': " << m << "\n";
        }
        (*signatures)[s.id] = sig;
        std::cout << "sar author: wrote " << name << ".png" << (sim ? ", _camera.png" : "")
                  << (top_ ? ", _top.png" : "") << "\n";
        any = true;
      } else {
        img = LoadImage(name + ".png");
      }
      previews.push_back(std::move(img));
      labels.push_back(ZeroPadded(i + 1, 2) + "  " + s.id + ": " + s.title);
    }
    if (any && previews.size() > 1) {
      SavePng(out_ + "/contact_sheet.png", lesson::ContactSheet(previews, labels, 3, 420));
      std::cout << "sar author: wrote " << out_ << "/contact_sheet.png\n";
    }
    std::cout.flush();
  }

  static std::string Fixed(double v, int digits) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(digits);
    os << v;
    return os.str();
  }

  CLI::App *new_ = nullptr, *check_ = nullptr, *preview_ = nullptr;
  std::string lesson_, rig_, out_ = "out/preview", only_step_, platform_ = "auto";
  std::string from_, unit_, base_, up_ = "z";
  double deviation_mm_ = 0.1;
  bool subassemblies_ = false, force_ = false;
  double time_s_ = 0.5, watch_for_s_ = 0, top_px_per_mm_ = 1.0;
  bool json_ = false, camera_ = false, watch_ = false, top_ = false;
};

}  // namespace

std::unique_ptr<Command> AddAuthorCommand(CLI::App& app) { return std::make_unique<AuthorCommand>(app); }

}  // namespace sar::app
