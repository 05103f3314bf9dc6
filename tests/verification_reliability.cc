// How often is the placement check wrong? (docs/verification.md; issue #11.) Step executions of
// the demo's bearing, shaft and cover steps on the simulated rig (the runtime believing its
// calibration; the twin's true poses as ground truth), a share of them with a fault: the wrong
// part, turned, upside down, offset, not seated, missing (a skipped step), an extra part left
// beside the assembly, an unknown object (a tool, a mug, a carton) on the bench away from the
// place, a hand still over the part. Each execution: the twin's bench set, two
// checks of half a second of pooled frames each (the settle time: both must say placed), the
// verdict against the truth. A step is acceptable when the expected part truly stands within the
// tolerance of where it goes (its turn symmetry taken out) and no hand is over it.
// Prints per fault kind the executions, the verdicts, the wrong accepts and the wrong rejects.
// Also: how many acceptable executions would have shown the operator a problem before being
// confirmed, and how long confirming took from the part at rest.
// Usage: verification_reliability [executions, default 500] [fault share, default 0.45] [seed, default 7]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>
#include <random>
#include <string>

#include "bench_tools.h"
#include "sar/assets/mesh.h"
#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/placement.h"
#include "sar/tracking/tracking.h"

using namespace sar;
using namespace sar::tracking;

namespace {

constexpr double kWithinM = 0.002, kWithinDeg = 4;  // the demo lesson's tolerances
// The session's rhythm (session/src/verifier.cc, session.cc): a check every kEvery frames on the
// last kPooled frames (from kMinPooled on), the first of them searching, and after the first check
// that says placed the next one at the next frame; the step confirmed when two checks in a row
// say placed and the first of them pooled frames from kSettleS before. The
// first window is the first half second of frames; the session goes on checking, so a step is
// also counted as confirmed within the 2 s of kFrames.
constexpr int kPooled = 15, kMinPooled = 6, kEvery = 3, kFirstWindow = 15, kFrames = 60;
constexpr double kSettleS = 0.3;

struct Execution {
  std::string step, fault;
  bool acceptable = false;
  bool accepted = false;     ///< confirmed within the first window
  bool accepted_2s = false;  ///< confirmed within kFrames
  int problems_shown = 0;    ///< checks before confirming that show the operator a problem (two in a row agree)
  double confirm_s = -1;     ///< from the first frame of the part at rest, clear of a hand
  std::string verdict;       ///< of the last check
};

// What the parts truly look like, from how the demo's content makes them (apps/tools/
// make_demo_content.cc), not from the check's own symmetry finder: the bearing is a plain
// cylinder (the same at every turn and either way up), the shaft turns freely in its bearing
// (a turn about its axis is no fault), the cover has a breather off its middle (it goes on one way only).
struct TrueSymmetry {
  int order = 1;       ///< 0: every turn about the vertical
  bool flips = false;  ///< the same upside down
};
const std::map<std::string, TrueSymmetry> kTruth = {
    {"bearing", {0, true}}, {"shaft", {0, false}}, {"cover", {1, false}}};

// The true error of a part at `pose` against `target`, its symmetry taken out: at its centre, mm,
// and the angle, degrees.
void TrueError(const Pose& pose,
               const Pose& target,
               const Eigen::Vector3d& centre,
               const TrueSymmetry& sym,
               double* mm,
               double* deg) {
  Pose rel = target.Inverse() * pose;
  *mm = (rel * centre - centre).norm() * 1000;
  if (sym.flips && (rel.RotationMatrix() * Eigen::Vector3d::UnitZ()).z() < 0) {
    rel = rel * Pose(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), Eigen::Vector3d::Zero());
  }
  const Eigen::Matrix3d r = rel.RotationMatrix();
  const Eigen::Vector3d up = r * Eigen::Vector3d::UnitZ();
  const double tilt = std::acos(std::clamp(up.z(), -1.0, 1.0));
  const Eigen::Matrix3d turn = Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()).toRotationMatrix() * r;
  double spin = std::atan2(turn(1, 0), turn(0, 0));
  if (sym.order == 0) {
    spin = 0;
  } else if (sym.order > 1) {
    spin -= (2 * M_PI / sym.order) * std::round(spin / (2 * M_PI / sym.order));
  }
  *deg = std::hypot(tilt, spin) * 180 / M_PI;
}

}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::max(1, std::atoi(argv[1])) : 500;
  const double share = argc > 2 ? std::atof(argv[2]) : 0.45;
  const unsigned seed = argc > 3 ? static_cast<unsigned>(std::atoi(argv[3])) : 7;
  const std::string demo = std::string(SAR_SOURCE_DIR) + "/content/demo/";
  const std::vector<std::string> steps = {"bearing", "shaft", "cover"};

  rig::Rig rig = devices::LoadCalibratedRig("sim");
  rig.scene.hand.clear();
  rig.scene.bins.clear();
  const Pose housing = Pose::FromEulerXyz(0, 0, 20 * M_PI / 180, {0.0, 0.20, 0.0});
  const Pose away = Pose::FromEulerXyz(0, 0, 0, {3.0, 3.0, 0.0});  // off the bench, out of view
  for (rig::SimPart& p : rig.scene.parts) {
    p.in_bin.clear();
    p.workbench_from_object = p.name == "housing" ? housing : away;
  }
  // The unknown objects: the tools of recognition_bench, off the bench until a fault puts one on.
  std::filesystem::create_directories("out/verification");
  for (const std::string& tool : bench::kTools) {
    rig::SimPart p;
    p.name = tool, p.mesh = "out/verification/" + tool + ".glb", p.albedo = bench::ToolAlbedo(tool);
    p.workbench_from_object = away;
    SaveGlb(p.mesh, bench::Tool(tool));
    rig.scene.parts.push_back(p);
  }
  auto platform = gfx::CreatePlatform();
  sim::Simulator sim(rig, *platform);

  registration::ModelOptions mo;
  mo.up_in_model = registration::ModelOptions::UpFrom(housing);
  std::map<std::string, PlacementCandidate> parts;
  for (const std::string& name : steps) {
    const auto model =
        registration::Model::Prepare(LoadMesh(demo + "parts/" + name + ".glb"), 1.0, mo, "out/model_cache");
    parts[name] = {name, model, FindTurnSymmetry(*model)};
    std::printf("%s: turn symmetry of order %d\n", name.c_str(), parts[name].symmetry.order);
  }
  const auto housing_model =
      registration::Model::Prepare(LoadMesh(demo + "gearbox_housing.glb"), 1.0, mo, "out/model_cache");

  // The housing as the runtime knows it: tracked for a second.
  TrackerOptions to;
  to.model.up_in_model = mo.up_in_model;
  PartTracker tracker(housing_model, rig.depth.intrinsics, rig.depth.workbench_from_device, to);
  PoseEstimate e;
  uint64_t frame = 0;
  double t = 0;
  for (int i = 0; i < 30; ++i, ++frame, t += 1.0 / 30) {
    DepthFrame f = sim.RenderDepth(t, frame);
    devices::CorrectDepth(rig, &f);
    e = tracker.Update(f);
  }
  if (!e.valid) {
    std::fprintf(stderr, "the housing was not found: %s\n", e.reason.c_str());
    return 1;
  }
  const Pose tracked = e.workbench_from_part;

  const PlacementCheck check(rig.depth.intrinsics, rig.depth.workbench_from_device);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const std::vector<std::string> faults = {"wrong_part",
                                           "turned",
                                           "upside_down",
                                           "offset",
                                           "not_seated",
                                           "missing",
                                           "extra_part",
                                           "unknown_object",
                                           "hand_over"};
  std::vector<Execution> runs;
  for (int k = 0; k < n; ++k) {
    Execution x;
    const int si = static_cast<int>(u(rng) * 3) % 3;
    x.step = steps[si];
    x.fault = u(rng) < share ? faults[static_cast<size_t>(u(rng) * faults.size()) % faults.size()] : "none";
    // The cover's step has no part left to mistake it for or to leave beside it.
    while (si == 2 && (x.fault == "wrong_part" || x.fault == "extra_part"))
      x.fault = faults[static_cast<size_t>(u(rng) * faults.size()) % faults.size()];
    // The part after this step's: put instead of it, or left beside the assembly.
    const std::string later =
        si < 2 ? steps[static_cast<size_t>(si + 1 + static_cast<int>(u(rng) * (2 - si)) % (2 - si))] : "";
    // The assembly so far: the parts of the earlier steps where they go.
    for (const std::string& p : steps) sim.SetPartPose(p, away);
    for (const std::string& tool : bench::kTools) sim.SetPartPose(tool, away);
    for (int j = 0; j < si; ++j) sim.SetPartPose(steps[j], housing);
    const PlacementCandidate& expected = parts[x.step];
    const Eigen::Vector3d centre = expected.model->bounds().center().cast<double>();
    // A correct placement is not perfect: within 0.5 mm and 0.5 degrees.
    const Pose jitter = Pose::FromEulerXyz((u(rng) - 0.5) * 0.6 * M_PI / 180,
                                           (u(rng) - 0.5) * 0.6 * M_PI / 180,
                                           (u(rng) - 0.5) * 1.0 * M_PI / 180,
                                           {(u(rng) - 0.5) * 0.0007, (u(rng) - 0.5) * 0.0007, 0});
    const Pose about_centre(Eigen::Quaterniond::Identity(), centre), back(Eigen::Quaterniond::Identity(), -centre);
    Pose placed = housing * about_centre * jitter * back;
    std::string put = x.step;
    rig::HandKeyframe hand{0, {9, 9, 9}};
    bool with_hand = false;
    if (x.fault == "wrong_part") {
      // The later part where this one goes: each is drawn at its own place on the housing.
      put = later;
      placed = housing;
    } else if (x.fault == "turned") {
      const double deg = std::vector<double>{30, 45, 90, 180}[static_cast<size_t>(u(rng) * 4) % 4];
      placed = housing * about_centre * Pose::FromEulerXyz(0, 0, deg * M_PI / 180, {0, 0, 0}) * back;
    } else if (x.fault == "upside_down") {
      placed = housing * about_centre * Pose::FromEulerXyz(M_PI, 0, 0, {0, 0, 0}) * back;
    } else if (x.fault == "offset") {
      const double mm = 4 + 6 * u(rng), a = 2 * M_PI * u(rng);
      placed = housing * Pose(Eigen::Quaterniond::Identity(), {mm / 1000 * std::cos(a), mm / 1000 * std::sin(a), 0});
    } else if (x.fault == "not_seated") {
      placed = housing * Pose(Eigen::Quaterniond::Identity(), {0, 0, (3 + 5 * u(rng)) / 1000});
    } else if (x.fault == "missing") {
      put.clear();
    } else if (x.fault == "hand_over") {
      with_hand = true;
    }
    if (!put.empty()) sim.SetPartPose(put, placed);
    if (x.fault == "extra_part") {
      // A later part left on the bench 18 cm beside the housing (its mesh's bottom is 7 cm up).
      sim.SetPartPose(later, Pose::FromEulerXyz(0, 0, 0, {0.18, 0.20, -0.07}));
    }
    if (x.fault == "unknown_object") {
      // A tool lying 13-24 cm from the housing's middle, any way round, where the depth sensor
      // sees it (the housing's footprint reaches about 8 cm out).
      const std::string& tool =
          bench::kTools[static_cast<size_t>(u(rng) * bench::kTools.size()) % bench::kTools.size()];
      const Pose device_from_workbench = rig.depth.workbench_from_device.Inverse();
      Eigen::Vector3d at;
      do {
        const double r = 0.13 + 0.11 * u(rng), a = 2 * M_PI * u(rng);
        at = housing.translation() + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0);
        at.z() = 0;
      } while (!rig.depth.intrinsics.InImage(rig.depth.intrinsics.Project(device_from_workbench * at)));
      x.fault += "/" + tool;
      sim.SetPartPose(tool, Pose::FromEulerXyz(0, 0, 2 * M_PI * u(rng), at));
    }
    if (with_hand) {
      Eigen::AlignedBox3d box;
      for (int c = 0; c < 8; ++c)
        box.extend(placed *
                   expected.model->bounds().corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>());
      hand.fingertip = Eigen::Vector3d(box.center().x(), box.center().y(), box.max().z() + 0.03 + 0.03 * u(rng));
    }
    sim.SetHand(with_hand ? std::vector<rig::HandKeyframe>{hand} : std::vector<rig::HandKeyframe>{});

    // The truth: is the expected part where it goes, within the tolerance, with no hand over it?
    if (put == x.step && !with_hand) {
      double mm = 0, deg = 0;
      TrueError(placed, housing, centre, kTruth.at(x.step), &mm, &deg);
      x.acceptable = mm <= kWithinM * 1000 && deg <= kWithinDeg;
    }
    // The known assembly: the tracked housing and the earlier parts where they go on it.
    std::vector<KnownSurface> assembly = {{housing_model, tracked}};
    for (int j = 0; j < si; ++j) assembly.push_back({parts[steps[j]].model, tracked});
    std::vector<PlacementCandidate> candidates = {expected};
    for (int j = si + 1; j < 3; ++j) candidates.push_back(parts[steps[j]]);
    PlacementReading last;  // as the session keeps it: the last reading that found a part
    std::deque<DepthFrame> pool;
    int in_row = 0;
    double since = -1, last_search = -1e9;
    int next_check = kMinPooled;
    PlacementReading::Verdict previous = PlacementReading::Verdict::kMissing;
    for (int f = 1; f <= kFrames; ++f, ++frame, t += 1.0 / 30) {
      pool.push_back(sim.RenderDepth(t, frame));
      devices::CorrectDepth(rig, &pool.back());
      while (pool.size() > kPooled) pool.pop_front();
      if (f < next_check) continue;
      std::vector<const DepthFrame*> pooled;
      for (const DepthFrame& d : pool) pooled.push_back(&d);
      const bool search = t - last_search >= 1.0;
      const PlacementReading r = check.Check(pooled,
                                             candidates,
                                             tracked,
                                             kWithinM,
                                             kWithinDeg * M_PI / 180,
                                             assembly,
                                             search,
                                             last.part.empty() ? nullptr : &last);
      if (r.searched) last_search = t;
      if (!r.part.empty()) last = r;
      x.verdict = ToString(r.verdict);
      next_check = f + kEvery;
      if (r.verdict == PlacementReading::Verdict::kPlaced) {
        ++in_row;
        if (in_row == 1) next_check = f + 1;  // the second check at the next frame
        if (since < 0) since = r.first_frame_s;
        if (in_row >= 2 && pool.back().timestamp_s - since >= kSettleS - 1e-9) {
          x.accepted = f <= kFirstWindow;
          x.accepted_2s = true;
          x.confirm_s = f / 30.0;
          break;
        }
      } else {
        in_row = 0, since = -1;
        // Shown as the session shows it: the same problem in two checks in a row.
        const bool problem =
            r.verdict != PlacementReading::Verdict::kObstructed && r.verdict != PlacementReading::Verdict::kMissing;
        x.problems_shown += problem && previous == r.verdict;
      }
      previous = r.verdict;
    }
    runs.push_back(x);
    if ((k + 1) % 50 == 0) std::fprintf(stderr, "%d of %d\n", k + 1, n);
  }

  // The figures.
  std::map<std::string, std::map<std::string, int>> verdicts;
  std::map<std::string, int> count, wrong_accept, wrong_reject, acceptable;
  int total_wa = 0, total_wr = 0, total_acceptable = 0, total_faulty = 0, total_wa_2s = 0, total_wr_2s = 0;
  for (const Execution& x : runs) {
    const std::string key = x.step + "/" + x.fault;
    ++count[key], ++verdicts[key][x.verdict];
    acceptable[key] += x.acceptable;
    if (x.accepted && !x.acceptable) ++wrong_accept[key], ++total_wa;
    if (!x.accepted && x.acceptable) ++wrong_reject[key], ++total_wr;
    total_wa_2s += x.accepted_2s && !x.acceptable;
    total_wr_2s += !x.accepted_2s && x.acceptable;
    total_acceptable += x.acceptable;
    total_faulty += !x.acceptable;
  }
  std::printf(
      "\n%-22s %5s %10s %12s %12s  verdicts\n", "step/fault", "runs", "acceptable", "wrong accept", "wrong reject");
  for (const auto& [key, c] : count) {
    std::string v;
    for (const auto& [name, m] : verdicts[key]) v += name + " " + std::to_string(m) + ", ";
    std::printf("%-22s %5d %10d %12d %12d  %s\n",
                key.c_str(),
                c,
                acceptable[key],
                wrong_accept[key],
                wrong_reject[key],
                v.c_str());
  }
  std::printf(
      "\n%d step executions, %d not acceptable (%.1f %%): wrong accepts %d (%.2f %% of those), wrong rejects %d (%.2f "
      "%% of the %d acceptable)\n",
      n,
      total_faulty,
      100.0 * total_faulty / n,
      total_wa,
      total_faulty ? 100.0 * total_wa / total_faulty : 0.0,
      total_wr,
      total_acceptable ? 100.0 * total_wr / total_acceptable : 0.0,
      total_acceptable);
  std::printf("within 2 s of checks: wrong accepts %d (%.2f %%), wrong rejects %d (%.2f %%)\n",
              total_wa_2s,
              total_faulty ? 100.0 * total_wa_2s / total_faulty : 0.0,
              total_wr_2s,
              total_acceptable ? 100.0 * total_wr_2s / total_acceptable : 0.0);
  std::vector<double> confirm;
  int flicker = 0;
  for (const Execution& x : runs) {
    if (!x.acceptable) continue;
    flicker += x.problems_shown > 0;
    if (x.confirm_s >= 0) confirm.push_back(x.confirm_s);
  }
  std::printf("acceptable executions that showed a problem before they were confirmed: %d (%.2f %%)\n",
              flicker,
              total_acceptable ? 100.0 * flicker / total_acceptable : 0.0);
  std::printf("confirmed, from the part at rest and clear: median %.2f s, p95 %.2f s (%zu)\n",
              Percentile(confirm, 0.5),
              Percentile(confirm, 0.95),
              confirm.size());
  return 0;
}
