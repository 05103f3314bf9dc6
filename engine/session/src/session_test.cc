// The teaching session: its log, its rules, and whole sessions on the simulated rig with the
// scripted operator (every step in order, every jump, exactly the expected log), and with a
// depth sensor that stops delivering frames for a while.
#include "sar/session/session.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "sar/core/paths.h"
#include "sar/devices/devices.h"
#include "sar/session/report.h"
#include "sar/session/runtime.h"
#include "sar/session/scripted_operator.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace sar::session {
namespace {

lesson::Lesson Demo() { return lesson::LoadLessonOrThrow(test::SourceDir() + "/content/demo/lesson.yaml"); }

std::string FreshLog(const std::string& name) {
  const std::string p = test::OutputDir() + "/" + name;
  fs::remove(p);
  return p;
}

// The log as "event:detail" strings, in the form OperatorPlan::expected uses.
std::vector<std::string> Sequence(const std::vector<LogEvent>& events) {
  std::vector<std::string> out;
  for (const LogEvent& e : events) {
    const nlohmann::json j = nlohmann::json::parse(e.json);
    if (e.event == "step_entered" || e.event == "step_left") out.push_back(e.event + ":" + j.value("step", ""));
    if (e.event == "button") out.push_back("button:" + j.value("button", ""));
    if (e.event == "video") out.push_back("video:" + j.value("action", ""));
    if (e.event == "session_end") out.push_back("session_end");
  }
  return out;
}

// The bench's touch settings live in its rig file (issue #14): read over the defaults, and a bad
// one named by the rig file's line and key.
TEST(RigTouchOptions, ReadFromTheRigFilesTouchSection) {
  std::ifstream in(test::SourceDir() + "/content/sim/rig.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (size_t at = text.find("../demo/"); at != std::string::npos; at = text.find("../demo/"))
    text.replace(at, 8, test::SourceDir() + "/content/demo/");
  auto rig_with = [&](const std::string& name, const std::string& touch) {
    const std::string path = test::OutputDir() + "/" + name;
    std::ofstream(path) << text << touch;
    return rig::LoadRig(path);
  };
  const touch::TouchOptions defaults;
  const rig::Rig plain = rig_with("rig_no_touch.yaml", "");
  EXPECT_EQ(RigTouchOptions(plain).min_points, defaults.min_points);
  const rig::Rig tuned = rig_with("rig_touch.yaml", "touch:\n  min_points: 9\n  dwell_s: 0.4\n");
  const touch::TouchOptions o = RigTouchOptions(tuned);
  EXPECT_EQ(o.min_points, 9);
  EXPECT_DOUBLE_EQ(o.dwell_s, 0.4);
  EXPECT_DOUBLE_EQ(o.guard_m, defaults.guard_m);
  const rig::Rig bad = rig_with("rig_bad_touch.yaml", "touch:\n  dwell_s: 0.4\n  min_pionts: 9\n");
  try {
    RigTouchOptions(bad);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(e.where().file.find("rig_bad_touch.yaml"), std::string::npos);
    EXPECT_EQ(e.where().key, "touch.min_pionts");
    EXPECT_NE(std::string(e.what()).find("min_points"), std::string::npos) << e.what();
  }
}

TEST(SessionLog, AppendsWholeLinesAndCutsATornLastLine) {
  const std::string path = FreshLog("log_torn.jsonl");
  const std::string before = UtcTimestamp(std::chrono::system_clock::now());
  {
    SessionLog log(path);
    log.Append("session_start", 0, R"({"resumed": false})");
    log.Append("step_entered", 0.5, R"({"step": "a"})");
  }
  { std::ofstream(path, std::ios::app) << R"({"event":"butt)"; }  // killed in the middle of a write
  SessionLog log(path);
  EXPECT_TRUE(log.repaired());
  ASSERT_EQ(log.previous().size(), 2u);
  EXPECT_EQ(log.previous()[1].event, "step_entered");
  log.Append("button", 1.0, R"({"button": "next"})");
  // Every line of the file parses.
  std::ifstream in(path);
  std::string line;
  int lines = 0;
  const std::string after = UtcTimestamp(std::chrono::system_clock::now());
  while (std::getline(in, line)) {
    EXPECT_NO_THROW(nlohmann::json::parse(line)) << line;
    // Each line carries the wall clock in UTC, to the millisecond (ISO 8601 sorts as time does).
    const std::string utc = nlohmann::json::parse(line).value("utc", "");
    EXPECT_TRUE(std::regex_match(utc, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z)"))) << line;
    EXPECT_LE(before, utc);
    EXPECT_LE(utc, after);
    ++lines;
  }
  EXPECT_EQ(lines, 3);
}

TEST(SessionLog, UtcTimestampsAreIso8601WithMilliseconds) {
  const auto epoch = std::chrono::system_clock::time_point{};
  EXPECT_EQ(UtcTimestamp(epoch + std::chrono::milliseconds(1234)), "1970-01-01T00:00:01.234Z");
  // 2026-12-17 23:59:59.999 UTC is 1797551999 s after the epoch.
  EXPECT_EQ(UtcTimestamp(epoch + std::chrono::milliseconds(1797551999999)), "2026-12-17T23:59:59.999Z");
}

// `sar report`'s reading of logs (issue #14): units from fresh starts, a resumed run added to its
// unit, statuses, step times summed over visits, a torn last line left out with a warning.
TEST(CycleReport, UnitsStepsAndStatusesFromALog) {
  const std::string path = FreshLog("report.jsonl");
  {
    std::ofstream f(path);
    auto start = [&](const char* serial, bool resumed) {
      f << R"({"event":"session_start","t":0,"utc":"2026-12-18T08:00:00.000Z","title":"GB-20","lesson_revision":"1.0","serial":")"
        << serial << R"(","resumed":)" << (resumed ? "true" : "false") << "}\n";
    };
    auto step = [&](const char* id, int index, double s) {
      f << R"({"event":"step_entered","t":0,"utc":"2026-12-18T08:00:01.000Z","step":")" << id << R"(","index":)"
        << index << "}\n";
      f << R"({"event":"step_left","t":0,"utc":"2026-12-18T08:00:02.000Z","step":")" << id << R"(","duration_s":)" << s
        << "}\n";
    };
    start("A-1", false);
    step("housing", 0, 10), step("bearing", 1, 4), step("housing", 0, 2);  // housing visited twice
    f << R"({"event":"session_end","t":16,"utc":"2026-12-18T08:00:16.000Z"})"
      << "\n";
    start("A-2", false);
    step("housing", 0, 7);
    f << R"x({"event":"session_stopped","t":7,"utc":"2026-12-18T08:01:00.000Z","reason":"interrupted (SIGINT)","aborted":true})x"
      << "\n";
    start("A-2", true);
    step("bearing", 1, 5);
    f << R"({"event":"session_end","t":5,"utc":"2026-12-18T09:00:00.000Z"})"
      << "\n";
    start("A-3", false);
    step("housing", 0, 9);
    f << R"({"event":"step_ent)";  // torn
  }
  const CycleReport r = ReadCycleReport({path});
  ASSERT_EQ(r.step_ids, (std::vector<std::string>{"housing", "bearing"}));
  ASSERT_EQ(r.units.size(), 3u);
  EXPECT_EQ(r.units[0].serial, "A-1");
  EXPECT_EQ(r.units[0].status, "complete");
  EXPECT_DOUBLE_EQ(r.units[0].step_s[0], 12);
  EXPECT_EQ(r.units[0].visits[0], 2);
  EXPECT_DOUBLE_EQ(r.units[0].cycle_s(), 16);
  EXPECT_EQ(r.units[1].status, "complete");
  EXPECT_EQ(r.units[1].runs, 2);
  EXPECT_DOUBLE_EQ(r.units[1].cycle_s(), 12);
  EXPECT_EQ(r.units[1].end_utc, "2026-12-18T09:00:00.000Z");
  EXPECT_EQ(r.units[2].status, "open");
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("torn last line"), std::string::npos) << r.warnings[0];
  const std::string csv = UnitsCsv(r);
  EXPECT_NE(csv.find("unit,serial,operator,start_utc,end_utc,status,runs,cycle_s,housing_s,bearing_s\n"),
            std::string::npos)
      << csv;
  EXPECT_NE(csv.find("\n2,A-2,,2026-12-18T08:00:00.000Z,2026-12-18T09:00:00.000Z,complete,2,12.000,7.000,5.000\n"),
            std::string::npos)
      << csv;
  const std::string steps = StepsCsv(r);
  EXPECT_EQ(std::count(steps.begin(), steps.end(), '\n'), 1 + 3 * 2);
  // The page: a box per step over the 2 complete units, a point per complete unit.
  const std::string html = ReportHtml(r);
  auto count = [&](const std::string& what) {
    int n = 0;
    for (size_t at = html.find(what); at != std::string::npos; at = html.find(what, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("<svg"), 2);
  EXPECT_EQ(count("<rect"), 2);
  EXPECT_EQ(count("<circle"), 2);
  EXPECT_NE(html.find("3 units, 2 complete, 1 open"), std::string::npos);
  // A garbled line in the middle is an error naming it.
  { std::ofstream(path, std::ios::app) << "\n{\"event\":\"x\",\"t\":1}\n"; }
  try {
    ReadCycleReport({path});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().line, 20);  // the torn line, now with more after it
  }
}

TEST(SessionLog, AGarbledLineInTheMiddleIsAnInputError) {
  const std::string path = FreshLog("log_garbled.jsonl");
  { std::ofstream(path) << "{\"event\":\"session_start\",\"t\":0}\nnot json\n{\"event\":\"x\",\"t\":1}\n"; }
  try {
    SessionLog log(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().line, 2);
  }
}

TEST(TeachingSession, ButtonsNavigateJumpAndControlTheVideo) {
  const lesson::Lesson l = Demo();
  SessionLog log(FreshLog("rules.jsonl"));
  TeachingSession s(l, &log, {}, 0, 0.0, "test");
  auto press = [&](const std::string& b, double t) {
    touch::TouchEvent e;
    e.region = b;
    e.time_s = t;
    s.OnTouch({e}, {}, t);
  };
  EXPECT_EQ(s.step(), 0);
  EXPECT_TRUE(s.Snapshot(0.5).video_playing);  // autoplay
  press("play_pause", 1.0);
  EXPECT_FALSE(s.Snapshot(1.5).video_playing);
  touch::TouchEvent seek;
  seek.kind = touch::TouchEvent::Kind::kSeek;
  seek.region = "seek";
  seek.fraction = 0.5;
  s.OnTouch({seek}, {}, 2.0);
  EXPECT_NEAR(s.Snapshot(2.0).video_s, 1.0, 1e-9);  // the housing step's clip is 0..2 s
  press("next", 3.0);
  EXPECT_EQ(s.step(), 1);
  press("previous", 4.0);
  EXPECT_EQ(s.step(), 0);
  press("redo_bolts", 4.5);  // not shown at this step: no jump (the session goes by the step's jumps)
  for (double t = 5; s.step() < 5; t += 1) press("next", t);
  press("redo_bolts", 20.0);
  EXPECT_EQ(l.steps[s.step()].id, "bolts");
  press("next", 21.0);
  press("next", 22.0);
  EXPECT_TRUE(s.finished());
  EXPECT_EQ(ResumeStep(l, log.CurrentSession()), -1);  // finished: nothing to resume
  const auto times = CycleTimes(l, log.CurrentSession());
  EXPECT_EQ(times[4].visits, 2);
  EXPECT_NEAR(times[0].total_s, 3.0 + 1.0, 1e-9);  // 0..3, then back at 4..5
}

TEST(TeachingSession, ASensorThatStopsIsReportedAndRecovered) {
  const lesson::Lesson l = Demo();
  SessionLog log(FreshLog("sensor.jsonl"));
  TeachingSession s(l, &log, {}, 0, 0.0, "test");
  for (double t = 0; t < 1.0; t += 0.1) s.OnDepthFrame(t), s.Tick(t);
  EXPECT_TRUE(s.Snapshot(1.0).status.empty());
  s.Tick(2.0);
  EXPECT_NE(s.Snapshot(2.0).status.find("no frames for"), std::string::npos) << s.Snapshot(2.0).status;
  s.OnDepthFrame(2.5);
  EXPECT_TRUE(s.Snapshot(2.5).status.empty());
  const auto seq = log.CurrentSession();
  int lost = 0, back = 0;
  for (const auto& e : seq) {
    lost += e.event == "sensor" && e.json.find("\"lost\"") != std::string::npos;
    back += e.event == "sensor" && e.json.find("\"back\"") != std::string::npos;
  }
  EXPECT_EQ(lost, 1);
  EXPECT_EQ(back, 1);
}

// A session at 2 frames per second, with no camera and no progress line, ending after max_s.
RuntimeOptions Quiet(double max_s) {
  RuntimeOptions o;
  o.render_fps = 2;
  o.camera_fps = 0;
  o.progress = false;
  o.max_s = max_s;
  return o;
}

// The simulated rig with nothing on the bench and nobody at it.
rig::Rig EmptyBench() {
  rig::Rig rig = devices::LoadCalibratedRig("sim");
  rig.scene.parts.clear();
  rig.scene.hand.clear();
  return rig;
}

TEST(Runtime, TheScriptedSimSessionVisitsEveryStepTakesEveryJumpAndLogsExactlyThePlan) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  SessionLog log(FreshLog("e2e.jsonl"));
  RuntimeOptions o = Quiet(0);
  const OperatorPlan plan = PlanOperator(l, 0, o.session.touch);
  o.operator_script = plan.script;
  o.max_s = plan.end_s + 5;
  const RuntimeReport r = RunSession(l, rig, log, 0, o);
  EXPECT_TRUE(r.finished);
  const std::vector<std::string> expected_visits = {
      "housing", "bearing", "shaft", "cover", "bolts", "inspection", "bolts", "inspection"};
  EXPECT_EQ(r.visited, expected_visits);
  EXPECT_EQ(Sequence(log.CurrentSession()), plan.expected);
  // The housing was found by the tracker at the start and never lost.
  int found = 0, lost = 0;
  for (const auto& e : log.CurrentSession()) {
    found += e.event == "tracking" && e.json.find("\"found\"") != std::string::npos;
    lost += e.event == "tracking" && e.json.find("\"lost\"") != std::string::npos;
  }
  EXPECT_EQ(found, 1);
  EXPECT_EQ(lost, 0);
  std::cout << "[ figures  ] " << r.Summary(l) << "\n";
}

// A lesson whose steps end on evidence (issue #11): the bearing, then the shaft, onto the housing.
lesson::Lesson VerifiedLesson() {
  const std::string text = R"(version: 1
meta: {title: Verified, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.33, 0.38], size_mm: [290, 250], text_mm: 13}
  buttons:
    - {name: next, action: next, centre: [0.11, 0.05], size_mm: [36, 36]}
  bins:
    - {name: bearings, label: the left bin, centre: [-0.42, 0.04], size_mm: [140, 100]}
parts:
  - {name: housing, mesh: gearbox_housing.glb, workbench_from_part: {translation: [0, 0.2, 0], rotation_deg: [0, 0, 20]}}
  - {name: bearing, mesh: parts/bearing.glb, assembled: {relative_to: housing}, bin: bearings}
  - {name: shaft, mesh: parts/shaft.glb, assembled: {relative_to: housing}}
steps:
  - {id: bearing, title: Bearing, confirm: {part: bearing}}
  - {id: shaft, title: Shaft, confirm: {all: [{part: shaft}, {part: bearing}]}}
)";
  std::vector<lesson::Problem> problems;
  lesson::Lesson l = lesson::ParseLesson(text, test::SourceDir() + "/content/demo/verified.yaml", &problems);
  for (const lesson::Problem& p : problems) ADD_FAILURE() << p.ToString();
  return l;
}

// The twin for it: the housing where the lesson says, the bearing and the shaft in a bin.
rig::Rig BenchWithABin(rig::Rig rig) {
  rig.scene.parts.clear();
  rig.scene.hand.clear();
  rig::SimBin bin;
  bin.name = "left";
  bin.workbench_from_bin = Pose::FromEulerXyz(0, 0, 0, {-0.42, 0.04, 0});
  rig.scene.bins.push_back(bin);
  const std::string demo = test::SourceDir() + "/content/demo/";
  rig.scene.parts.push_back({"housing",
                             demo + "gearbox_housing.glb",
                             1.0,
                             {0.6, 0.6, 0.62},
                             Pose::FromEulerXyz(0, 0, 20 * M_PI / 180, {0, 0.2, 0})});
  for (const auto& [name, x] : {std::pair{"bearing", -0.03}, {"shaft", 0.03}}) {
    rig::SimPart p{
        name, demo + "parts/" + name + ".glb", 1.0, {0.7, 0.7, 0.72}, Pose::FromEulerXyz(0, 0, 0, {x, 0, 0})};
    p.in_bin = "left";
    rig.scene.parts.push_back(p);
  }
  return rig;
}

// A step that ends on evidence (issue #11): the scripted operator takes the part it asks for
// from where the twin has it and sets it down where the lesson says it goes.
TEST(ScriptedOperator, CarriesEachPartAStepAsksForToWhereTheLessonSaysItGoes) {
  const lesson::Lesson l = VerifiedLesson();
  const OperatorPlan plan = PlanOperator(l, 0, touch::TouchOptions{});
  ASSERT_EQ(plan.script.carries.size(), 2u) << "the bearing once, though the second step asks for it again";
  EXPECT_EQ(plan.script.carries[0].part, "bearing");
  EXPECT_EQ(plan.script.carries[1].part, "shaft");
  const std::vector<std::string> expected = {
      "step_entered:bearing", "step_left:bearing", "step_entered:shaft", "step_left:shaft", "session_end"};
  EXPECT_EQ(plan.expected, expected) << "the session sees each part in place: no button";

  // The twin plays it: each part from its bin onto the housing, where the lesson says it goes.
  const rig::Rig rig = BenchWithABin(rig::AsDrawn(rig::LoadRig("sim")));
  const Pose housing = l.FindPart("housing")->workbench_from_part;
  auto platform = gfx::CreatePlatform();
  sim::Simulator twin(rig, *platform);
  twin.Play(plan.script);  // throws for carries that overlap
  for (const char* name : {"bearing", "shaft"}) {
    EXPECT_GT(TranslationError(twin.PartPoseAt(name, 0.0), housing), 0.1) << name << " starts in the bin";
    EXPECT_LT(TranslationError(twin.PartPoseAt(name, plan.end_s), housing), 1e-9) << name;
    EXPECT_LT(RotationErrorRad(twin.PartPoseAt(name, plan.end_s), housing), 1e-9) << name;
  }
  // The press that ends each step comes after its carry.
  EXPECT_GT(plan.end_s, plan.script.carries[1].EndS());
}

// Steps that end on evidence, end to end on the realistic twin: the operator carries each part
// from the bin onto the housing, the session sees it in place and goes on by itself.
TEST(Runtime, StepsEndWhenTheSessionSeesEachPartInPlace) {
  const lesson::Lesson l = VerifiedLesson();
  const rig::Rig rig = BenchWithABin(devices::LoadCalibratedRig("sim"));
  SessionLog log(FreshLog("verified.jsonl"));
  RuntimeOptions o = Quiet(0);
  o.model_cache_dir = test::OutputDir() + "/model_cache";
  const OperatorPlan plan = PlanOperator(l, 0, o.session.touch);
  o.operator_script = plan.script;
  o.max_s = plan.end_s + 5;
  const RuntimeReport r = RunSession(l, rig, log, 0, o);
  EXPECT_TRUE(r.finished) << r.Summary(l);
  EXPECT_EQ(Sequence(log.CurrentSession()), plan.expected);
  int verified = 0;
  std::vector<double> latency;
  for (const LogEvent& e : log.CurrentSession()) {
    const nlohmann::json j = nlohmann::json::parse(e.json);
    if (e.event == "verification") std::cout << "[ figures  ] " << e.t << " s " << j.dump() << "\n";
    if (e.event == "step_left") {
      EXPECT_EQ(j.value("how", ""), "verified") << e.json;
    }
    if (e.event != "verified") continue;
    // From the part let go (the carry's release; the hand is clear of it half a second later).
    const rig::Carry& c = plan.script.carries[static_cast<size_t>(verified)];
    latency.push_back(e.t - c.EndS());
    EXPECT_LT(j.value("error_mm", 99.0), 2.0) << e.json;
    ++verified;
  }
  EXPECT_EQ(verified, 2);
  for (double s : latency) std::cout << "[ figures  ] confirmed " << s << " s after the hand left the part\n";
  // The report's per-step summary says the same.
  ASSERT_EQ(r.verifications.size(), 2u);
  for (const RuntimeReport::StepVerification& v : r.verifications) {
    EXPECT_EQ(v.how, "verified") << v.step;
    EXPECT_LT(v.error_mm, 2.0) << v.step;
    EXPECT_GT(v.confidence, 0.5) << v.step;
  }
  EXPECT_EQ(r.verifications[0].step, "bearing");
  std::cout << "[ figures  ] " << r.Summary(l) << "\n";
}

// The operator's planned mistakes (a scenario file, issue #11): the shaft taken instead of the
// bearing, then the shaft set down 5 mm high. The session names each, draws it on the bench in
// red, and goes on only once the operator has put it right; the twin's truth agrees.
TEST(Runtime, MistakesAreShownOnTheBenchAndTheStepWaitsUntilTheyArePutRight) {
  const lesson::Lesson l = VerifiedLesson();
  rig::Rig rig = BenchWithABin(devices::LoadCalibratedRig("sim"));
  const std::string scenario = test::OutputDir() + "/mistakes.yaml";
  std::ofstream(scenario) << "version: 1\n"
                             "mistakes:\n"
                             "  - {step: bearing, kind: wrong_part, part: shaft}\n"
                             "  - {step: shaft, kind: not_seated, mm: 5}\n";
  const std::vector<Mistake> mistakes = LoadMistakes(scenario, l);
  ASSERT_EQ(mistakes.size(), 2u);
  SessionLog log(FreshLog("mistakes.jsonl"));
  RuntimeOptions o = Quiet(0);
  o.render_fps = 5;
  o.model_cache_dir = test::OutputDir() + "/model_cache";
  const OperatorPlan plan = PlanOperator(l, 0, o.session.touch, {}, mistakes);
  // The shaft there and back, the bearing, the shaft high, the shaft again.
  ASSERT_EQ(plan.script.carries.size(), 5u);
  EXPECT_TRUE(plan.script.carries[1].back);
  o.operator_script = plan.script;
  o.max_s = plan.end_s + 5;
  std::map<std::string, int> drawn, red;  // problem kind -> frames it was drawn in, and of those with red
  o.on_projector_frame = [&](const Image& frame, const lesson::StepState& st, double) {
    for (const lesson::BenchProblem& p : st.problems) {
      ++drawn[lesson::ToString(p.kind)];
      int n = 0;
      for (int y = 0; y < frame.height; ++y)
        for (int x = 0; x < frame.width; ++x) {
          const uint8_t* px = frame.at(x, y);
          n += px[0] > 200 && px[1] < 80 && px[2] < 80;
        }
      red[lesson::ToString(p.kind)] += n > 100;
    }
  };
  const RuntimeReport r = RunSession(l, rig, log, 0, o);
  EXPECT_TRUE(r.finished) << r.Summary(l);
  EXPECT_EQ(Sequence(log.CurrentSession()), plan.expected);
  // What the session said, step by step, before each verified.
  std::map<std::string, std::set<std::string>> problems;
  std::map<std::string, double> verified_at;
  for (const LogEvent& e : log.CurrentSession()) {
    const nlohmann::json j = nlohmann::json::parse(e.json);
    if (e.event == "verification")
      std::cout << "[ figures  ] " << e.t << " s " << j.value("kind", "") << " " << j.value("problem", "") << ": "
                << j.value("message", "") << "\n";
    if (e.event == "verification" && j.contains("problem")) {
      problems[j["step"]].insert(j["problem"]);
      if (j["problem"] == "wrong_part") {
        EXPECT_EQ(j["evidence"].value("seen", ""), "shaft") << e.json;
        EXPECT_NE(j.value("message", "").find("this is the shaft"), std::string::npos) << e.json;
      }
      EXPECT_LT(e.t, plan.script.carries[j["step"] == "bearing" ? 2 : 4].EndS()) << "shown before it is put right";
    }
    if (e.event == "verified") verified_at[j["step"]] = e.t;
  }
  EXPECT_TRUE(problems["bearing"].count("wrong_part"));
  EXPECT_TRUE(problems["shaft"].count("not_seated"));
  EXPECT_FALSE(problems["bearing"].count("offset") || problems["bearing"].count("turned"));
  // Each step ends only after the operator's correction, and the twin's truth is right then.
  ASSERT_TRUE(verified_at.count("bearing") && verified_at.count("shaft"));
  EXPECT_GT(verified_at["bearing"], plan.script.carries[2].ReleaseS());
  EXPECT_GT(verified_at["shaft"], plan.script.carries[4].ReleaseS());
  // On the bench: the wrong part and the raised one drawn, in red where it is the wrong part.
  for (const auto& [kind, n] : drawn)
    std::cout << "[ figures  ] " << kind << " drawn in " << n << " frames, " << red[kind] << " with red\n";
  EXPECT_GT(drawn["wrong_part"], 8);
  EXPECT_GT(2 * red["wrong_part"], drawn["wrong_part"]) << "the shaft outlined in red";
  EXPECT_GT(drawn["not_seated"], 8);
  ASSERT_EQ(r.verifications.size(), 2u);
  EXPECT_EQ(r.verifications[0].problems, std::vector<std::string>{"wrong_part"});
  std::cout << "[ figures  ] " << r.Summary(l) << "\n";
}

// The other mistakes: a part left on the bench beside the assembly does not stop the bearing's
// step, a hand left over the shaft pauses its step until it goes, and a skipped step is an
// override the operator presses.
TEST(Runtime, AnExtraPartBesideDoesNotCountAndAHandOverThePartPausesTheStep) {
  const lesson::Lesson l = VerifiedLesson();
  const std::string scenario = test::OutputDir() + "/mistakes_other.yaml";
  std::ofstream(scenario) << "version: 1\n"
                             "mistakes:\n"
                             "  - {step: bearing, kind: extra_part, part: shaft, at: [0.22, 0.02]}\n"
                             "  - {step: shaft, kind: hand_over, notice_s: 2.0}\n";
  const std::vector<Mistake> mistakes = LoadMistakes(scenario, l);
  SessionLog log(FreshLog("mistakes_other.jsonl"));
  RuntimeOptions o = Quiet(0);
  o.model_cache_dir = test::OutputDir() + "/model_cache";
  const OperatorPlan plan = PlanOperator(l, 0, o.session.touch, {}, mistakes);
  ASSERT_EQ(plan.script.carries.size(), 3u) << "the shaft onto the bench, the bearing, the shaft from the bench";
  EXPECT_EQ(plan.script.carries[0].part, "shaft");
  EXPECT_NEAR(plan.script.carries[0].to.translation().z(), -0.07, 0.002) << "its lowest point on the bench";
  o.operator_script = plan.script;
  o.max_s = plan.end_s + 5;
  const RuntimeReport r = RunSession(l, BenchWithABin(devices::LoadCalibratedRig("sim")), log, 0, o);
  EXPECT_TRUE(r.finished) << r.Summary(l);
  EXPECT_EQ(Sequence(log.CurrentSession()), plan.expected);
  std::map<std::string, double> verified_at;
  bool paused = false;
  for (const LogEvent& e : log.CurrentSession()) {
    const nlohmann::json j = nlohmann::json::parse(e.json);
    if (e.event == "verification" && j["step"] == "bearing") {
      EXPECT_FALSE(j.contains("problem") && j["problem"] != "missing") << "the shaft beside it: " << e.json;
    }
    if (e.event == "verification" && j["step"] == "shaft" && e.t > plan.script.carries[2].start_s)
      paused = paused || j.value("paused", false);
    if (e.event == "verified") verified_at[j["step"]] = e.t;
  }
  EXPECT_TRUE(paused) << "the hand over the shaft is shown as a pause";
  ASSERT_TRUE(verified_at.count("bearing") && verified_at.count("shaft"));
  EXPECT_GT(verified_at["shaft"], plan.script.carries[2].EndS() + 2.0) << "not while the hand is over it";
  std::cout << "[ figures  ] " << r.Summary(l) << "\n";

  // A skipped step: no carry, the next button pressed.
  const std::string skip = test::OutputDir() + "/mistakes_skip.yaml";
  std::ofstream(skip) << "version: 1\nmistakes:\n  - {step: bearing, kind: skip}\n";
  const OperatorPlan skipped = PlanOperator(l, 0, o.session.touch, {}, LoadMistakes(skip, l));
  ASSERT_GE(skipped.expected.size(), 3u);
  EXPECT_EQ(skipped.expected[1], "button:next");
  EXPECT_EQ(skipped.script.carries.front().part, "shaft") << "the bearing is not carried";
}

// A scenario file with a mistake the lesson cannot have: the file, line and key named.
TEST(ScriptedOperator, AScenarioFileThatDoesNotFitTheLessonIsAnError) {
  const lesson::Lesson l = VerifiedLesson();
  const auto error = [&](const std::string& body) {
    const std::string path = test::OutputDir() + "/bad_mistakes.yaml";
    std::ofstream(path) << "version: 1\nmistakes:\n" << body;
    try {
      LoadMistakes(path, l);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error("  - {step: bearing, kind: wrong_prat, part: shaft}\n").find("did you mean 'wrong_part'"),
            std::string::npos);
  EXPECT_NE(error("  - {step: lid, kind: turned}\n").find("no step 'lid'"), std::string::npos);
  EXPECT_NE(error("  - {step: bearing, kind: wrong_part, part: housing2}\n").find("no part 'housing2'"),
            std::string::npos);
  EXPECT_NE(error("  - {step: bearing, kind: wrong_part, part: bearing}\n").find("the step's own part"),
            std::string::npos);
  const std::string e = error("  - {step: bearing, kind: offset, mm: -2}\n");
  EXPECT_NE(e.find("bad_mistakes.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("mm"), std::string::npos) << e;
}

// No housing on the bench: the tracker says so, the outline relative to it is hidden, and the
// status line tells the operator.
TEST(Runtime, AnAbsentPartIsReportedAndItsContentHidden) {
  const lesson::Lesson l = Demo();
  SessionLog log(FreshLog("absent.jsonl"));
  const RuntimeReport r = RunSession(l, EmptyBench(), log, 5, Quiet(1.5));  // the inspection step
  bool said = false;
  for (const std::string& s : r.statuses) said = said || s.find("looking for the housing") != std::string::npos;
  EXPECT_TRUE(said);
  int lost = 0;
  for (const auto& e : log.CurrentSession())
    lost += e.event == "tracking" && e.json.find("\"lost\"") != std::string::npos;
  EXPECT_EQ(lost, 1);
}

// The same bench with the housing marked `track: false`: nothing looks for it, and its content
// stays at the lesson's fixture pose (issue #14: a placement guide on an empty fixture).
TEST(Runtime, APartNotTrackedKeepsItsContentAtTheFixture) {
  lesson::Lesson l = Demo();
  ASSERT_EQ(l.parts[0].name, "housing");
  l.parts[0].track = false;
  SessionLog log(FreshLog("untracked.jsonl"));
  RuntimeOptions o = Quiet(1.5);
  int hidden = 0, frames = 0;
  o.on_projector_frame = [&](const Image&, const lesson::StepState& st, double) {
    hidden += st.parts_lost.count("housing") > 0;
    ++frames;
  };
  const RuntimeReport r = RunSession(l, EmptyBench(), log, 5, o);
  EXPECT_GT(frames, 0);
  EXPECT_EQ(hidden, 0);
  for (const std::string& s : r.statuses) EXPECT_EQ(s.find("looking for"), std::string::npos) << s;
  for (const auto& e : log.CurrentSession()) EXPECT_NE(e.event, "tracking");
}

// A part's `tracking:` section in the lesson reaches its tracker: the same bench, with the search
// asked for a confidence no fit reaches, never finds the housing; a misspelt key stops the
// session before it starts, naming the lesson's line and key.
TEST(Runtime, APartsTrackerOptionsComeFromTheLesson) {
  const auto found = [](const lesson::Lesson& l, const std::string& name) {
    SessionLog log(FreshLog(name));
    RunSession(l, devices::LoadCalibratedRig("sim"), log, 5, Quiet(1.5));
    int n = 0;
    for (const auto& e : log.CurrentSession())
      n += e.event == "tracking" && e.json.find("\"found\"") != std::string::npos;
    return n;
  };
  const std::string dir = test::OutputDir() + "/tracking_options";
  std::filesystem::create_directories(dir);
  std::filesystem::copy(test::SourceDir() + "/content/demo",
                        dir,
                        std::filesystem::copy_options::recursive | std::filesystem::copy_options::overwrite_existing);
  const auto with_tracking = [&](const std::string& section) {
    std::ifstream in(dir + "/lesson.yaml");
    std::stringstream text;
    text << in.rdbuf();
    std::string yaml = text.str();
    const std::string anchor = "    workbench_from_part: {translation: [0.0, 0.20, 0.0], rotation_deg: [0, 0, 20]}\n";
    yaml.replace(yaml.find(anchor), anchor.size(), anchor + section);  // the housing, the first part
    const std::string path = dir + "/lesson_" + std::to_string(yaml.size()) + ".yaml";
    std::ofstream(path) << yaml;
    return path;
  };
  const lesson::Lesson strict = lesson::LoadLessonOrThrow(
      with_tracking("    tracking: {search_min_confidence: 1.0, search_sure_confidence: 1.0}\n"));
  ASSERT_TRUE(strict.parts[0].tracking);
  EXPECT_EQ(found(Demo(), "tracking_default.jsonl"), 1);
  EXPECT_EQ(found(strict, "tracking_strict.jsonl"), 0);

  const std::string misspelt = with_tracking("    tracking:\n      track: {max_distanse_m: 0.03}\n");
  const lesson::Lesson bad = lesson::LoadLessonOrThrow(misspelt);  // the lesson does not read the options
  SessionLog log(FreshLog("tracking_bad.jsonl"));
  try {
    RunSession(bad, devices::LoadCalibratedRig("sim"), log, 5, Quiet(1.5));
    ADD_FAILURE() << "a misspelt tracker option ran";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().file, misspelt);
    // The line of the misspelt key: the housing's pose line, then "tracking:", then it.
    std::ifstream in(misspelt);
    std::string line;
    int n = 0, at = 0;
    while (std::getline(in, line) && !at) {
      ++n;
      if (line.find("max_distanse_m") != std::string::npos) at = n;
    }
    EXPECT_EQ(e.where().line, at) << e.what();
    EXPECT_NE(std::string(e.what()).find("max_distance_m"), std::string::npos) << e.what();
  }
}

// Step 1's placement guide is drawn relative to the fixture (a frame: a part with track: false
// and no mesh), so it shows on the empty fixture while the tracker still looks for the housing;
// drawn relative to the housing, it would stay dark until the housing is found.
TEST(Runtime, ThePlacementGuideShowsOnTheEmptyFixture) {
  const auto green_per_frame = [](const lesson::Lesson& l, const std::string& name) {
    SessionLog log(FreshLog(name));
    RuntimeOptions o = Quiet(1.5);
    long green = 0, frames = 0;
    bool looking = false;
    o.on_projector_frame = [&](const Image& img, const lesson::StepState& st, double) {
      if (st.step != 0) return;
      ++frames;
      looking = looking || st.status.find("looking for the housing") != std::string::npos;
      for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
          const uint8_t* d = img.at(x, y);
          green += d[1] > 200 && d[0] < 90 && d[2] < 120;  // the guide's colour, (0.1, 1.0, 0.2)
        }
    };
    RunSession(l, EmptyBench(), log, 0, o);
    EXPECT_GT(frames, 0);
    EXPECT_TRUE(looking) << "the housing is not on the bench: the status says it is looked for";
    return frames ? static_cast<double>(green) / frames : 0.0;
  };
  const lesson::Lesson demo = Demo();
  ASSERT_EQ(demo.steps[0].models[0].relative_to, "fixture");
  const lesson::Part* fixture = demo.FindPart("fixture");
  ASSERT_TRUE(fixture);
  EXPECT_FALSE(fixture->track);
  EXPECT_TRUE(fixture->mesh.empty());
  lesson::Lesson on_housing = demo;
  on_housing.steps[0].models[0].relative_to = "housing";
  const double guide = green_per_frame(demo, "guide_fixture.jsonl");
  const double hidden = green_per_frame(on_housing, "guide_housing.jsonl");
  std::printf("guide's pixels per frame on the empty fixture: %.0f relative to the fixture, %.0f to the housing\n",
              guide,
              hidden);
  EXPECT_GT(guide, 60);  // the outline's lines, one or two pixels wide
  EXPECT_LT(hidden, guide / 10);
}

TEST(TeachingSession, ContentOfALostPartIsHidden) {
  const lesson::Lesson l = Demo();
  TeachingSession s(l, nullptr, {}, 5, 0.0, "test");
  EXPECT_TRUE(s.Snapshot(0).parts_lost.empty());  // no tracker: the fixture pose is used
  s.OnTracking("housing", false, Pose(), "searching", "not found", 0.1);
  EXPECT_EQ(s.Snapshot(0.1).parts_lost.count("housing"), 1u);
  const Pose moved(Eigen::Quaterniond::Identity(), {0.05, 0.25, 0});
  s.OnTracking("housing", true, moved, "tracking", "", 0.2);
  const lesson::StepState st = s.Snapshot(0.2);
  EXPECT_TRUE(st.parts_lost.empty());
  EXPECT_NEAR(st.part_poses.at("housing").translation().x(), 0.05, 1e-12);
}

devices::DepthSourceOptions RealTime() {
  devices::DepthSourceOptions o;
  o.pace_real_time = true;
  return o;
}

// A source that stops delivering between two times (a cable pulled and plugged in again).
class StallingSource final : public FrameSource {
 public:
  StallingSource(std::unique_ptr<FrameSource> inner, double from_s, double to_s)
      : inner_(std::move(inner)), from_(from_s), to_(to_s), start_(std::chrono::steady_clock::now()) {}
  std::string Describe() const override { return "stalling " + inner_->Describe(); }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return false; }
  std::optional<DepthFrame> NextDepth() override {
    const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    if (now >= from_ && now < to_) std::this_thread::sleep_for(std::chrono::duration<double>(to_ - now));
    return inner_->NextDepth();
  }
  std::optional<ColorFrame> NextColor() override { return std::nullopt; }

 private:
  std::unique_ptr<FrameSource> inner_;
  double from_, to_;
  std::chrono::steady_clock::time_point start_;
};

TEST(Runtime, RenderingGoesOnWhileTheSensorStallsAndTheStatusSaysSo) {
  const lesson::Lesson l = Demo();
  rig::Rig rig = devices::LoadCalibratedRig("sim");
  rig.depth.fps = 10;  // the simulated sensor paced in real time on a loaded 2-core machine
  SessionLog log(FreshLog("stall.jsonl"));
  RuntimeOptions o;
  o.simulated_clock = false;
  o.render_fps = 8;
  o.camera_fps = 0;
  o.progress = false;
  o.max_s = 6.0;
  o.make_source = [rig] {
    return std::make_unique<StallingSource>(devices::OpenDepthSource(rig, RealTime()), 2.0, 4.0);
  };
  // Frames drawn before the stall and during it (session time is the wall clock here).
  int before = 0, during = 0;
  o.on_projector_frame = [&](const Image&, const lesson::StepState&, double t) {
    before += t >= 0.5 && t < 2.0;
    during += t >= 2.2 && t < 3.8;
  };
  const RuntimeReport r = RunSession(l, rig, log, 0, o);
  EXPECT_FALSE(r.finished);
  // Frames kept coming through the stall at about the rate they came before it. The rate is the
  // machine's, not render_fps: a loaded 2-core machine draws fewer than 8 a second with OSMesa.
  // A renderer that waited for the sensor would draw none in the stall.
  EXPECT_GE(during, std::max(2, static_cast<int>(0.5 * before * 1.6 / 1.5)))
      << before << " before, " << during << " during";
  EXPECT_EQ(r.sensor_gaps, 1);
  bool shown = false;
  for (const std::string& s : r.statuses) shown = shown || s.rfind("depth sensor: no frames for", 0) == 0;
  EXPECT_TRUE(shown);
  int back = 0;
  for (const auto& e : log.CurrentSession())
    back += e.event == "sensor" && e.json.find("\"back\"") != std::string::npos;
  EXPECT_EQ(back, 1);
  std::cout << "[ figures  ] wall clock, sensor stalled 2 s: " << r.projector_frames << " projector frames in 6 s ("
            << before << " in the 1.5 s before the stall, " << during << " in 1.6 s of it); " << r.Summary(l) << "\n";
}

// --- Faults in the runtime's threads: each is caught, logged and shown; the sensor and tracking
// recover, a failed renderer ends the session cleanly and the next run resumes it.

// The events of one kind in the log, parsed.
std::vector<nlohmann::json> Events(const SessionLog& log, const std::string& kind) {
  std::vector<nlohmann::json> out;
  for (const LogEvent& e : log.CurrentSession()) {
    if (e.event == kind) out.push_back(nlohmann::json::parse(e.json));
  }
  return out;
}

bool StatusSaid(const RuntimeReport& r, const std::string& text) {
  for (const std::string& s : r.statuses) {
    if (s.find(text) != std::string::npos) return true;
  }
  return false;
}

// The demo from `start` to its end with the scripted operator, no tracking: a short session.
RuntimeOptions ShortSession(const lesson::Lesson& l, int start) {
  RuntimeOptions o;
  o.render_fps = 4;
  o.camera_fps = 0;
  o.progress = false;
  o.track_parts = false;
  OperatorOptions oo;
  oo.take_jumps = false;
  oo.try_video = false;
  const OperatorPlan plan = PlanOperator(l, start, o.session.touch, oo);
  o.operator_script = plan.script;
  o.max_s = plan.end_s + 5;
  return o;
}

// Wraps the twin's sensor: throws (or delivers a frame of the wrong size) once, at frame `at`.
class FaultySource final : public FrameSource {
 public:
  enum class Fault { kThrow, kWrongSize };
  FaultySource(std::unique_ptr<FrameSource> inner,
               uint64_t at,
               Fault fault,
               std::shared_ptr<bool> fired,
               std::shared_ptr<uint64_t> next)
      : inner_(std::move(inner)), at_(at), fault_(fault), fired_(std::move(fired)), next_(std::move(next)) {}
  std::string Describe() const override { return "faulty " + inner_->Describe(); }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return false; }
  std::optional<DepthFrame> NextDepth() override {
    std::optional<DepthFrame> f = inner_->NextDepth();
    if (f && f->index >= at_ && !*fired_) {
      *fired_ = true;
      if (fault_ == Fault::kThrow) throw std::runtime_error("USB transfer failed");
      f->width /= 2;  // a frame that does not match the sensor's intrinsics
      f->depth_mm.resize(f->depth_mm.size() / 2);
    }
    if (f) *next_ = f->index + 1;
    return f;
  }
  std::optional<ColorFrame> NextColor() override { return std::nullopt; }

 private:
  std::unique_ptr<FrameSource> inner_;
  uint64_t at_;
  Fault fault_;
  std::shared_ptr<bool> fired_;
  std::shared_ptr<uint64_t> next_;
};

std::function<std::unique_ptr<FrameSource>()> FaultySensor(const rig::Rig& rig,
                                                           const RuntimeOptions& o,
                                                           uint64_t at,
                                                           FaultySource::Fault fault) {
  auto fired = std::make_shared<bool>(false);
  auto next = std::make_shared<uint64_t>(0);
  const rig::OperatorScript script = o.operator_script;
  return [rig, script, at, fault, fired, next]() -> std::unique_ptr<FrameSource> {
    devices::DepthSourceOptions so;
    so.script = script;
    so.first_frame = *next;  // a reopened sensor goes on where the last one stopped
    return std::make_unique<FaultySource>(devices::OpenDepthSource(rig, so), at, fault, fired, next);
  };
}

TEST(RuntimeFaults, ASensorThatThrowsIsLoggedOpenedAgainAndTheSessionFinishes) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  SessionLog log(FreshLog("fault_sensor.jsonl"));
  RuntimeOptions o = ShortSession(l, 5);
  o.make_source = FaultySensor(rig, o, 40, FaultySource::Fault::kThrow);
  const RuntimeReport r = RunSession(l, rig, log, 5, o);
  EXPECT_TRUE(r.finished) << r.Summary(l);
  EXPECT_TRUE(r.stopped_by.empty());
  ASSERT_EQ(r.errors.size(), 1u);
  const auto errors = Events(log, "error");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0]["thread"], "sensor thread");
  EXPECT_EQ(errors[0]["message"], "USB transfer failed");
  EXPECT_EQ(errors[0]["action"], "opening the sensor again");
  EXPECT_TRUE(StatusSaid(r, "error in the sensor thread: USB transfer failed"));
}

TEST(RuntimeFaults, ASensorThatKeepsFailingEndsTheSessionCleanly) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  SessionLog log(FreshLog("fault_sensor_dead.jsonl"));
  RuntimeOptions o = ShortSession(l, 4);
  o.sensor_retries = 2;
  o.make_source = []() -> std::unique_ptr<FrameSource> { throw InputError({"", 0, 0, ""}, "no OpenNI2 device found"); };
  const RuntimeReport r = RunSession(l, rig, log, 4, o);
  EXPECT_FALSE(r.finished);
  EXPECT_NE(r.stopped_by.find("no OpenNI2 device found"), std::string::npos) << r.stopped_by;
  EXPECT_EQ(Events(log, "error").size(), 3u);  // the first try and two more
  EXPECT_EQ(Events(log, "session_stopped").size(), 1u);
  EXPECT_EQ(ResumeStep(l, log.CurrentSession()), 4);
}

TEST(RuntimeFaults, ABadFrameIsSkippedByProcessingAndTheSessionFinishes) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  SessionLog log(FreshLog("fault_processing.jsonl"));
  RuntimeOptions o = ShortSession(l, 5);
  o.make_source = FaultySensor(rig, o, 40, FaultySource::Fault::kWrongSize);
  const RuntimeReport r = RunSession(l, rig, log, 5, o);
  EXPECT_TRUE(r.finished) << r.Summary(l);
  const auto errors = Events(log, "error");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0]["thread"], "processing thread");
  EXPECT_EQ(errors[0]["action"], "this frame is skipped");
}

// Finds the part where the lesson says it stands, except for frames [from, to) where it throws.
class FaultyTracking final : public PartTracking {
 public:
  FaultyTracking(Pose pose, uint64_t from, uint64_t to) : pose_(pose), from_(from), to_(to) {}
  PartSighting Update(const DepthFrame& f) override {
    if (f.index >= from_ && f.index < to_) throw std::runtime_error("model cache corrupt");
    return {true, pose_, "tracking", ""};
  }

 private:
  Pose pose_;
  uint64_t from_, to_;
};

TEST(RuntimeFaults, ATrackerThatThrowsHidesItsPartLogsOnceAndRecovers) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  SessionLog log(FreshLog("fault_tracking.jsonl"));
  RuntimeOptions o = ShortSession(l, 5);
  o.track_parts = true;
  o.make_tracker = [](const lesson::Part& p) -> std::unique_ptr<PartTracking> {
    return std::make_unique<FaultyTracking>(p.workbench_from_part, 30, 45);
  };
  int hidden = 0, shown_after = 0;
  o.on_projector_frame = [&](const Image&, const lesson::StepState& st, double t) {
    const bool lost = st.parts_lost.count("housing") > 0;
    if (t > 1.1 && t < 1.45) hidden += lost;
    if (t > 2.0) shown_after += !lost;
  };
  const RuntimeReport r = RunSession(l, rig, log, 5, o);
  EXPECT_TRUE(r.finished) << r.Summary(l);
  const auto errors = Events(log, "error");
  ASSERT_EQ(errors.size(), 1u) << "15 failing updates, one message: logged once";
  EXPECT_EQ(errors[0]["thread"], "tracking thread");
  EXPECT_EQ(errors[0]["message"], "housing: model cache corrupt");
  EXPECT_GT(hidden, 0) << "the outline is hidden while the tracker fails";
  EXPECT_GT(shown_after, 0) << "and shown again once it recovers";
  EXPECT_TRUE(StatusSaid(r, "error in the tracking thread: housing: model cache corrupt"));
}

// The next run after a stop: it opens the log again (every line parses, none torn) and runs the
// short session from the step the log resumes at (-1: none, and no run).
struct Resumed {
  int step = -1;
  RuntimeReport report;
};
Resumed ResumeFromLog(const lesson::Lesson& l, const rig::Rig& rig, const std::string& path) {
  SessionLog log(path);
  EXPECT_FALSE(log.repaired());
  Resumed next;
  next.step = ResumeStep(l, log.previous());
  if (next.step >= 0) next.report = RunSession(l, rig, log, next.step, ShortSession(l, next.step));
  return next;
}

TEST(RuntimeFaults, ARenderingErrorEndsTheSessionCleanlyAndTheNextRunResumesIt) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  const std::string path = FreshLog("fault_render.jsonl");
  {
    SessionLog log(path);
    RuntimeOptions o = ShortSession(l, 4);
    o.on_projector_frame = [](const Image&, const lesson::StepState& st, double) {
      if (st.step == 5) throw std::runtime_error("GL_OUT_OF_MEMORY");
    };
    const RuntimeReport r = RunSession(l, rig, log, 4, o);
    EXPECT_FALSE(r.finished);
    EXPECT_EQ(r.stopped_by, "rendering failed: GL_OUT_OF_MEMORY");
    const auto errors = Events(log, "error");
    ASSERT_EQ(errors.size(), 1u);
    EXPECT_EQ(errors[0]["thread"], "render thread");
    EXPECT_EQ(Events(log, "session_stopped").size(), 1u);
    EXPECT_TRUE(Events(log, "session_end").empty());
  }
  // Every line of the log parses, and it resumes at the step the renderer failed in.
  const Resumed next = ResumeFromLog(l, rig, path);
  ASSERT_EQ(next.step, 5);
  EXPECT_TRUE(next.report.finished) << next.report.Summary(l);
  EXPECT_TRUE(next.report.errors.empty());
}

// Ctrl-C, SIGTERM or the quit key mid-unit (issue #14): the session ends at its next frame, the
// log says it was aborted and why, every line of it parses, and the next run resumes the unit.
TEST(RuntimeFaults, AStopRequestEndsTheUnitAsAbortedAndTheNextRunResumesIt) {
  const lesson::Lesson l = Demo();
  const rig::Rig rig = devices::LoadCalibratedRig("sim");
  const std::string path = FreshLog("stop_request.jsonl");
  {
    SessionLog log(path);
    RuntimeOptions o = ShortSession(l, 4);
    o.unit = {"SN-0042", "ana"};
    int polls = 0;
    o.stop_request = [&polls]() -> std::string { return ++polls > 45 ? "interrupted (SIGINT)" : ""; };
    const RuntimeReport r = RunSession(l, rig, log, 4, o);
    EXPECT_FALSE(r.finished);
    EXPECT_TRUE(r.aborted);
    EXPECT_EQ(r.stopped_by, "interrupted (SIGINT)");
    const auto stopped = Events(log, "session_stopped");
    ASSERT_EQ(stopped.size(), 1u);
    EXPECT_EQ(stopped[0]["aborted"], true);
    EXPECT_EQ(stopped[0]["reason"], "interrupted (SIGINT)");
    EXPECT_TRUE(Events(log, "session_end").empty());
    const auto start = Events(log, "session_start");
    ASSERT_EQ(start.size(), 1u);
    EXPECT_EQ(start[0]["serial"], "SN-0042");
    EXPECT_EQ(start[0]["operator"], "ana");
    EXPECT_EQ(start[0]["lesson_revision"], l.version);
    EXPECT_EQ(start[0]["content_hash"], lesson::ContentHash(l));
  }
  const Resumed next = ResumeFromLog(l, rig, path);
  ASSERT_GE(next.step, 4);
  EXPECT_TRUE(next.report.finished) << next.report.Summary(l);
}

}  // namespace
}  // namespace sar::session
