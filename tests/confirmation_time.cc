// How long after a part comes to rest does the session confirm its step? (docs/verification.md;
// issue #11: median <= 0.5 s, p95 <= 1 s.) Sessions on the realistic twin, calibrated as a bench
// is: the scripted operator carries the bearing, the shaft and the cover from their bins onto the
// housing, each step ending on evidence. Runs differ in when the operator starts and how long it
// reads, so the carries fall at other phases of the check's rhythm. Ground truth from the twin's
// script: the part comes to rest when the hand lets go of it (the carry's release), and the hand
// is clear of the place half a second later (the carry's end).
// Prints per confirmation both latencies and the check's own time, then the median and p95.
// Usage: confirmation_time [runs, default 6] [seed, default 3]
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/lesson/lesson.h"
#include "sar/session/runtime.h"
#include "sar/session/scripted_operator.h"
#include "sar/session/session.h"

using namespace sar;

namespace {

constexpr const char* kLesson = R"(version: 1
meta: {title: Confirmation time, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.33, 0.38], size_mm: [290, 250], text_mm: 13}
    - {name: status, kind: status, centre: [0.0, 0.66], size_mm: [420, 30], text_mm: 14}
  buttons:
    - {name: next, action: next, centre: [0.11, 0.05], size_mm: [36, 36]}
  bins:
    - {name: left, label: the left bin, centre: [-0.45, 0.0], size_mm: [140, 100], height_mm: 40}
    - {name: right, label: the right bin, centre: [0.45, 0.0], size_mm: [140, 100], height_mm: 40}
parts:
  - {name: housing, mesh: gearbox_housing.glb, workbench_from_part: {translation: [0, 0.2, 0], rotation_deg: [0, 0, 20]}}
  - {name: bearing, mesh: parts/bearing.glb, assembled: {relative_to: housing}, bin: left}
  - {name: shaft, mesh: parts/shaft.glb, assembled: {relative_to: housing}, bin: left}
  - {name: cover, mesh: parts/cover.glb, assembled: {relative_to: housing}, bin: right}
steps:
  - {id: bearing, title: Bearing, confirm: {part: bearing, within_mm: 2, within_deg: 4}}
  - {id: shaft, title: Shaft, confirm: {part: shaft, within_mm: 2, within_deg: 4}}
  - {id: cover, title: Cover, confirm: {part: cover, within_mm: 2, within_deg: 4}}
)";

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(1, std::atoi(argv[1])) : 6;
  const unsigned seed = argc > 2 ? static_cast<unsigned>(std::atoi(argv[2])) : 3;
  const std::string demo = std::string(SAR_SOURCE_DIR) + "/content/demo/";
  std::vector<lesson::Problem> problems;
  const lesson::Lesson l = lesson::ParseLesson(kLesson, demo + "confirmation_time.yaml", &problems);
  for (const lesson::Problem& p : problems) std::fprintf(stderr, "%s\n", p.ToString().c_str());
  const rig::Rig rig = devices::LoadCalibratedRig("sim");  // the demo's bench: housing, two bins
  const std::string out = "out/confirmation_time";
  std::filesystem::create_directories(out);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> from_rest, from_clear, check_ms, with_check;
  std::printf("%-4s %-8s %10s %10s %9s\n", "run", "step", "rest->ok", "clear->ok", "check ms");
  for (int run = 0; run < runs; ++run) {
    const std::string path = out + "/run_" + std::to_string(run) + ".jsonl";
    std::filesystem::remove(path);
    session::SessionLog log(path);
    session::RuntimeOptions o;
    o.render_fps = 1;
    o.camera_fps = 0;
    o.progress = false;
    o.model_cache_dir = out + "/model_cache";
    session::OperatorOptions oo;
    oo.start_s = 1.5 + 0.5 * u(rng);
    oo.read_s = 0.6 + 0.5 * u(rng);
    const session::OperatorPlan plan = session::PlanOperator(l, 0, o.session.touch, oo);
    o.operator_script = plan.script;
    o.max_s = plan.end_s + 5;
    const session::RuntimeReport r = session::RunSession(l, rig, log, 0, o);
    if (!r.finished) {
      std::fprintf(stderr, "run %d did not finish: %s\n", run, r.Summary(l).c_str());
      return 1;
    }
    double last_check_ms = 0;
    for (const session::LogEvent& e : log.CurrentSession()) {
      const nlohmann::json j = nlohmann::json::parse(e.json);
      if (e.event == "verification") last_check_ms = j["evidence"].value("ms", 0.0);
      if (e.event != "verified") continue;
      const std::string step = j.value("step", "");
      const rig::Carry* carry = nullptr;
      for (const rig::Carry& c : plan.script.carries)
        if (c.part == step && c.ReleaseS() < e.t) carry = &c;
      if (!carry) continue;
      from_rest.push_back(e.t - carry->ReleaseS());
      from_clear.push_back(e.t - carry->EndS());
      check_ms.push_back(j["evidence"].value("ms", last_check_ms));
      // The log's times are the frames': on a bench the confirming check's own time comes on top.
      with_check.push_back(from_rest.back() + check_ms.back() / 1000);
      std::printf(
          "%-4d %-8s %9.2fs %9.2fs %9.1f\n", run, step.c_str(), from_rest.back(), from_clear.back(), check_ms.back());
    }
  }
  const auto line = [](const char* what, std::vector<double> v, const char* unit) {
    std::printf("%-40s median %.2f %s, p95 %.2f %s (%zu)\n",
                what,
                Percentile(v, 0.5),
                unit,
                Percentile(v, 0.95),
                unit,
                v.size());
  };
  std::printf("\n");
  line("from the part at rest (the hand lets go)", from_rest, "s");
  line("from the part at rest, with the check's time", with_check, "s");
  line("from the hand clear of the place", from_clear, "s");
  line("the confirming check's own time", check_ms, "ms");
  return 0;
}
