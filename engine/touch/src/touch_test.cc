// Touch detection on the simulated rig's depth sensor (Kinect noise model, docs/rig.md): noise
// and a passing hand give no events, short presses none, a held press exactly one, and 15 mm
// buttons are found in at least 99 % of presses.
#include "sar/touch/touch.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <random>

#include "sar/assets/mesh.h"
#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/core/yaml.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::touch {
namespace {

constexpr double kFps = 30.0;
const Eigen::Vector3d kAway(0.5, -0.3, 0.4);  // the fingertip out of view

// A detector that has learnt the empty bench of `sim`, watching `regions`.
TouchDetector LearntDetector(const rig::Rig& rig,
                             sim::Simulator& sim,
                             uint64_t& frame,
                             const std::vector<Region>& regions,
                             TouchOptions options = {}) {
  TouchDetector d(rig.depth.intrinsics, rig.depth.workbench_from_device, options);
  sim.SetHand({});
  while (!d.LearnBackground(sim.RenderDepth(0.0, frame++))) {
  }
  d.SetRegions(regions);
  return d;
}

// The depth pixels the detector reads: the simulator renders only these.
sim::PixelRect Watched(const TouchDetector& d) {
  const TouchDetector::Bounds b = d.CandidateBounds();
  return {b.x0, b.y0, b.x1, b.y1};
}

struct Bench {
  std::unique_ptr<gfx::Platform> platform = gfx::CreatePlatform();
  rig::Rig rig = [] {
    rig::Rig r = devices::LoadCalibratedRig("sim");
    r.scene.hand.clear();
    return r;
  }();
  sim::Simulator sim{rig, *platform};
  uint64_t frame = 0;
  std::function<void(const TouchDetector&)> watch;  ///< called after every frame, when set

  TouchDetector Detector(const std::vector<Region>& regions, TouchOptions options = {}) {
    return LearntDetector(rig, sim, frame, regions, options);
  }
  // Runs frames from t0 to t1 (seconds) and returns the events.
  std::vector<TouchEvent> Run(TouchDetector& d, double t0, double t1) {
    std::vector<TouchEvent> events;
    const sim::PixelRect only = Watched(d);
    for (double t = t0; t < t1 - 1e-9; t += 1.0 / kFps) {
      for (const TouchEvent& e : d.Process(sim.RenderDepth(t, frame++, &only))) events.push_back(e);
      if (watch) watch(d);
    }
    return events;
  }
};

Region Button(const std::string& name, double x, double y, double size_mm = 15) {
  Region r;
  r.name = name;
  r.workbench_from_region = Pose(Eigen::Quaterniond::Identity(), {x, y, 0});
  r.size_m = {size_mm / 1000, size_mm / 1000};
  return r;
}

// A press: the fingertip lands on (x, y) at t_down (just above the bench) and leaves at t_up.
std::vector<rig::HandKeyframe> Press(double x, double y, double t_down, double t_up) {
  const Eigen::Vector3d tip(x, y, 0.002);
  return {{t_down - 0.001, kAway}, {t_down, tip}, {t_up, tip}, {t_up + 0.001, kAway}};
}

// Where the finger's end must be for its pad to rest on (x, y): the simulated finger ends in a
// sphere of its radius whose bottom along the finger's axis is the fingertip keyframe, so tilted
// (sim::Simulator::SetFinger) the lowest point, under the sphere's centre, lies radius x sin(tilt)
// back along the finger.
Eigen::Vector2d EndForPad(double x, double y, double radius_m, double tilt_deg, double azimuth_deg) {
  const double t = tilt_deg * M_PI / 180, az = azimuth_deg * M_PI / 180;
  return {x - radius_m * std::sin(t) * std::sin(az), y + radius_m * std::sin(t) * std::cos(az)};
}

std::vector<Region> Row() {
  std::vector<Region> r;
  for (int i = 0; i < 5; ++i) {
    std::string name = "b";  // (not "b" + to_string: GCC 12 warns falsely, -Wrestrict)
    name += std::to_string(i);
    r.push_back(Button(name, -0.16 + 0.08 * i, 0.0));
  }
  Region strip;
  strip.kind = Region::Kind::kStrip;
  strip.name = "seek";
  strip.workbench_from_region = Pose(Eigen::Quaterniond::Identity(), {0.0, 0.10, 0});
  strip.size_m = {0.24, 0.026};
  r.push_back(strip);
  return r;
}

TEST(Touch, TenSimulatedMinutesOfSensorNoiseGiveNoEvents) {
  Bench bench;
  TouchDetector d = bench.Detector(Row());
  int max_points = 0, frames = 0;
  const sim::PixelRect only = Watched(d);
  size_t events = 0;
  for (int i = 0; i < static_cast<int>(10 * 60 * kFps); ++i, ++frames) {
    events += d.Process(bench.sim.RenderDepth(i / kFps, bench.frame++, &only)).size();
    for (const auto& [name, r] : d.reports()) max_points = std::max(max_points, r.points);
  }
  std::cout << "[ figures  ] " << frames << " frames of noise: " << events << " events, at most " << max_points
            << " points in a region (min_points " << d.options().min_points << ")\n";
  EXPECT_EQ(events, 0u);
  EXPECT_LT(max_points, d.options().release_points);
}

TEST(Touch, AHandPassingOverTheButtonsWithoutStoppingGivesNoEvents) {
  Bench bench;
  TouchDetector d = bench.Detector(Row());
  // Back and forth along the row at button height, 0.3 m/s, for 12 s (about 9 passes over 5 buttons).
  std::vector<rig::HandKeyframe> path;
  for (int pass = 0; pass <= 9; ++pass) {
    const double x = pass % 2 == 0 ? -0.22 : 0.22;
    path.push_back({pass * 0.44 / 0.3, {x, 0.0, 0.01}});
  }
  bench.sim.SetHand(path);
  const auto events = bench.Run(d, 0.0, 12.0);
  for (const TouchEvent& e : events) ADD_FAILURE() << "event on " << e.region << " at " << e.time_s << " s";
}

TEST(Touch, PressesShorterThanTheDwellGiveNoEvents) {
  Bench bench;
  TouchDetector d = bench.Detector(Row());
  std::vector<rig::HandKeyframe> path;
  for (int i = 0; i < 10; ++i) {
    for (const rig::HandKeyframe& k : Press(-0.16 + 0.08 * (i % 5), 0.0, 1.0 + i, 1.0 + i + 0.15)) path.push_back(k);
  }
  bench.sim.SetHand(path);
  EXPECT_TRUE(bench.Run(d, 0.0, 11.5).empty());
}

TEST(Touch, AHeldPressFiresOnceAndAgainAfterLifting) {
  Bench bench;
  TouchDetector d = bench.Detector(Row());
  std::vector<rig::HandKeyframe> path = Press(0.0, 0.0, 0.5, 2.5);  // b2, held 2 s
  for (const rig::HandKeyframe& k : Press(0.0, 0.0, 3.0, 4.0)) path.push_back(k);
  bench.sim.SetHand(path);
  auto first = bench.Run(d, 0.0, 2.0);
  std::cout << "[ figures  ] held press: " << d.reports().at("b2").points << " points in the region\n";
  for (const TouchEvent& e : bench.Run(d, 2.0, 2.8)) first.push_back(e);
  ASSERT_EQ(first.size(), 1u);
  EXPECT_EQ(first[0].region, "b2");
  EXPECT_NEAR(first[0].time_s, 0.5 + d.options().dwell_s, 2.0 / kFps);
  EXPECT_NEAR(first[0].centroid.x(), 0.0, 0.008);
  const auto second = bench.Run(d, 2.8, 4.5);
  ASSERT_EQ(second.size(), 1u);
  EXPECT_EQ(second[0].region, "b2");
}

TEST(Touch, TheSeekStripMapsTheFingerWithin2PercentOfItsLength) {
  Bench bench;
  TouchDetector d = bench.Detector(Row());
  for (double f : {0.1, 0.3, 0.5, 0.7, 0.9}) {
    bench.sim.SetHand(Press(-0.12 + 0.24 * f, 0.10, 10 * f + 0.2, 10 * f + 1.2));
    const auto events = bench.Run(d, 10 * f, 10 * f + 1.6);
    ASSERT_FALSE(events.empty()) << f;
    EXPECT_EQ(events[0].kind, TouchEvent::Kind::kSeek);
    for (const TouchEvent& e : events) EXPECT_NEAR(e.fraction, f, 0.02) << f;
  }
}

TEST(Touch, FifteenMillimetreButtonsAreFoundInAtLeast99PercentOfPresses) {
  Bench bench;
  TouchDetector d = bench.Detector({});
  std::mt19937 rng(15);
  std::uniform_real_distribution<double> ux(-0.25, 0.25), uy(0.0, 0.30);
  int found = 0, extra = 0;
  const int presses = 200;
  std::vector<int> held;  // points in the region while the finger is down
  double t = 0;
  for (int i = 0; i < presses; ++i) {
    double x = ux(rng), y = uy(rng);
    // Not on the gearbox housing that stands on the bench at (0, 0.2).
    while (std::hypot(x, y - 0.2) < 0.11) x = ux(rng), y = uy(rng);
    d.SetRegions({Button("b", x, y, 15)});
    bench.sim.SetHand(Press(x, y, t + 0.1, t + 0.7));
    auto events = bench.Run(d, t, t + 0.5);
    held.push_back(d.reports().at("b").points);
    for (const TouchEvent& e : bench.Run(d, t + 0.5, t + 1.0)) events.push_back(e);
    found += !events.empty();
    extra += events.size() > 1;
    t += 1.0;
  }
  std::sort(held.begin(), held.end());
  std::cout << "[ figures  ] points while pressed: min " << held.front() << ", 1st percentile " << held[presses / 100]
            << ", median " << held[presses / 2] << "\n";
  std::cout << "[ figures  ] 15 mm buttons: " << found << " of " << presses << " presses detected, " << extra
            << " with more than one event\n";
  EXPECT_GE(found, presses * 99 / 100);
  EXPECT_EQ(extra, 0);
}

// Issue #10's presses: anywhere on the button up to 3 mm inside its edge, fingers of 6 to 10 mm
// radius coming down 0 to 60 degrees from vertical from anywhere on the operator's side, held
// 0.3 to 1.5 s, on the realistic sensor (the rig's calibration, not its truth).
TEST(Touch, RealisticPressesOnFifteenMillimetreButtonsAreFound) {
  Bench bench;
  TouchDetector d = bench.Detector({});
  std::mt19937 rng(1510);
  std::uniform_real_distribution<double> ux(-0.25, 0.25), uy(0.0, 0.30), off(-0.0045, 0.0045), radius(0.006, 0.010),
      tilt(0.0, 60.0), azimuth(-60.0, 60.0), hold(0.3, 1.5);
  int found = 0, extra = 0, late = 0;
  const int presses = 200;
  double t = 0;
  std::vector<double> delays, pad_errors;  // each press's median over its frames
  for (int i = 0; i < presses; ++i) {
    double x = ux(rng), y = uy(rng);
    while (std::hypot(x, y - 0.2) < 0.11) x = ux(rng), y = uy(rng);  // not on the housing
    const double px = x + off(rng), py = y + off(rng), r = radius(rng), a = tilt(rng), az = azimuth(rng);
    const double held = hold(rng);
    d.SetRegions({Button("b", x, y, 15)});
    bench.sim.SetFinger(r, a, az);
    const Eigen::Vector2d end = EndForPad(px, py, r, a, az);
    bench.sim.SetHand(Press(end.x(), end.y(), t + 0.1, t + 0.1 + held));
    int most = 0, most_guard = 0, covered = 0;  // why a press is missed
    std::vector<double> pad_error;              // of this press's frames (truth: where the twin's pad rests)
    bench.watch = [&](const TouchDetector& det) {
      const RegionReport& rep = det.reports().at("b");
      most = std::max(most, rep.points), most_guard = std::max(most_guard, rep.guard_points);
      covered += rep.covered;
      if (rep.pad) pad_error.push_back((rep.pad->head<2>() - Eigen::Vector2d(px, py)).norm());
    };
    const auto events = bench.Run(d, t, t + held + 0.6);
    bench.watch = nullptr;
    if (!pad_error.empty()) {
      std::nth_element(pad_error.begin(), pad_error.begin() + pad_error.size() / 2, pad_error.end());
      pad_errors.push_back(pad_error[pad_error.size() / 2]);
    }
    found += !events.empty();
    extra += events.size() > 1;
    if (!events.empty()) delays.push_back(events[0].time_s - (t + 0.1));
    if (events.empty())
      std::cout << "[ missed   ] press " << i << ": " << (px - x) * 1000 << ", " << (py - y) * 1000
                << " mm from the centre, finger radius " << r * 1000 << " mm, tilt " << a << " deg from " << az
                << " deg, held " << held << " s: at most " << most << " points, " << most_guard
                << " in the guard ring, covered in " << covered << " frames\n";
    late += !events.empty() && events[0].time_s > t + 0.1 + held;
    t += held + 0.6;
  }
  std::sort(delays.begin(), delays.end());
  std::cout << "[ figures  ] realistic presses on 15 mm buttons: " << found << " of " << presses << " detected, "
            << extra << " with more than one event; touch to event median " << delays[delays.size() / 2] * 1000
            << " ms\n";
  std::sort(pad_errors.begin(), pad_errors.end());
  ASSERT_GE(pad_errors.size(), presses * 9u / 10);
  const double pad_median = pad_errors[pad_errors.size() / 2], pad_p95 = pad_errors[pad_errors.size() * 95 / 100];
  std::cout << "[ figures  ] the pad's estimate (each press's median) off by median " << pad_median * 1000
            << " mm, p95 " << pad_p95 * 1000 << " mm\n";
  EXPECT_LT(pad_median, 0.004);  // the outline's estimate, before the fit: 4.0 mm
  EXPECT_GE(found, presses * 99 / 100);
  EXPECT_EQ(extra, 0);
  EXPECT_EQ(late, 0) << "an event after the finger left";
}

// A bench where the operator's palm, forearm and a part come and go: they are not fingers.
struct BusyBench {
  std::unique_ptr<gfx::Platform> platform = gfx::CreatePlatform();
  rig::Rig rig = [] {
    rig::Rig r = devices::LoadCalibratedRig("sim");
    r.scene.hand.clear();
    const std::string dir = test::OutputDir();
    // A palm resting flat (a rounded slab 9 x 10 cm, 2.8 cm thick), a forearm lying on the bench
    // (a cylinder 7 cm across, 30 cm long) and a block put down (6 x 6 x 3 cm).
    SaveGlb(
        dir + "/touch_palm.glb",
        MakeMesh({Transformed(MakeCylinder(0.047f, 0.028f, 40), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.014f)))}));
    SaveGlb(dir + "/touch_forearm.glb",
            MakeMesh({Transformed(MakeCylinder(0.035f, 0.30f, 40),
                                  Eigen::Translation3f(0, 0, 0.035f) *
                                      Eigen::AngleAxisf(static_cast<float>(M_PI / 2), Eigen::Vector3f::UnitY()))}));
    SaveGlb(
        dir + "/touch_block.glb",
        MakeMesh({Transformed(MakeBox({0.06f, 0.06f, 0.03f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.015f)))}));
    for (const char* name : {"palm", "forearm", "block"})
      r.scene.parts.push_back({name, dir + "/touch_" + name + ".glb", 1.0, {0.7, 0.55, 0.45}, Away()});
    return r;
  }();
  sim::Simulator sim{rig, *platform};
  uint64_t frame = 0;
  static Pose Away() { return Pose(Eigen::Quaterniond::Identity(), {3, 3, 0}); }
  TouchDetector Detector(const std::vector<Region>& regions) { return LearntDetector(rig, sim, frame, regions); }
};

TEST(Touch, APalmAForearmOrAPartOnTheButtonsIsNotAPress) {
  BusyBench bench;
  const std::vector<Region> row = Row();
  TouchDetector d = bench.Detector(row);
  const sim::PixelRect only = Watched(d);
  std::mt19937 rng(1511);
  std::uniform_real_distribution<double> u(0, 1);
  std::map<std::string, int> events;
  double t = 0;
  const double stay_s = 4.0;
  const int placements = 18;
  for (int i = 0; i < placements; ++i) {
    for (const char* what : {"palm", "forearm", "block"}) {
      const Region& button = row[static_cast<size_t>(u(rng) * 5)];
      const Eigen::Vector3d c = button.workbench_from_region.translation();
      Pose pose;
      if (std::string(what) == "palm") {
        // Beside the button: its edge 2 to 8 mm from the button's, on any side.
        const double side = u(rng) * 2 * M_PI, gap = 0.002 + 0.006 * u(rng);
        const double reach = 0.0075 + gap + 0.047;
        pose = Pose(Eigen::Quaterniond::Identity(), c + reach * Eigen::Vector3d(std::cos(side), std::sin(side), 0));
      } else if (std::string(what) == "forearm") {
        // Across the row, at any angle within 40 degrees of it, over the button.
        const double yaw = (u(rng) - 0.5) * 80 * M_PI / 180;
        pose = Pose(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())),
                    c + Eigen::Vector3d(0, (u(rng) - 0.5) * 0.02, 0));
      } else {
        pose = Pose(Eigen::Quaterniond(Eigen::AngleAxisd(u(rng) * M_PI, Eigen::Vector3d::UnitZ())),
                    c + Eigen::Vector3d((u(rng) - 0.5) * 0.02, (u(rng) - 0.5) * 0.02, 0));
      }
      bench.sim.SetPartPose(what, pose);
      for (double s = t; s < t + stay_s - 1e-9; s += 1.0 / kFps) {
        for (const TouchEvent& e : d.Process(bench.sim.RenderDepth(s, bench.frame++, &only))) {
          ++events[what];
          std::cout << "[ false    ] " << what << " on " << e.region << " at " << e.time_s << " s\n";
        }
      }
      bench.sim.SetPartPose(what, BusyBench::Away());
      for (double s = t + stay_s; s < t + stay_s + 0.5; s += 1.0 / kFps)
        d.Process(bench.sim.RenderDepth(s, bench.frame++, &only));
      t += stay_s + 0.5;
    }
  }
  const double hours = t / 3600;
  int total = 0;
  for (const auto& [what, n] : events) total += n;
  std::cout << "[ figures  ] " << placements
            << " each of a palm beside, a forearm along the row and a block on the buttons, " << stay_s << " s each ("
            << t << " s): " << total << " false events (palm " << events["palm"] << ", forearm " << events["forearm"]
            << ", block " << events["block"] << "), " << total / hours << " per hour\n";
  EXPECT_EQ(events["palm"], 0);
  EXPECT_EQ(events["block"], 0);
  EXPECT_EQ(events["forearm"], 0);
}

// Ordinary work near the buttons (issue #10's false events per hour): what an operator does at a
// bench with a row of buttons and a strip, none of it a press. Episodes, drawn at random:
//  - reach: over the row (1.5-6 cm up, 0.25-0.6 m/s) to the bench behind the strip, work there
//    with the fingertip down for 0.5-2.5 s, come back;
//  - hover: the fingertip 5-8 cm over a button while reading it, 0.5-3 s, wavering by 3 mm;
//  - bench: the fingertip down on the bench 2-5 cm from a button's centre, 0.5-3 s;
//  - part: the block carried in 2-4 cm up and put down 1-3 cm beside a button, 2-6 s;
//  - palm: the palm lowered to rest 2-8 mm beside a button, 2-6 s;
//  - forearm: the forearm along the operator's reach over a button, 1-5 cm up, while the finger
//    works behind the row, 2-6 s.
// Between episodes, 0.5-2 s with nothing in view. SAR_TOUCH_SOAK_MINUTES sets the simulated time
// (3 by default; docs/teaching.md gives an hour's figures).
TEST(Touch, OrdinaryWorkNearTheButtonsGivesNoEvents) {
  BusyBench bench;
  const std::vector<Region> row = Row();
  TouchDetector d = bench.Detector(row);
  const sim::PixelRect only = Watched(d);
  const char* env = std::getenv("SAR_TOUCH_SOAK_MINUTES");
  const double minutes = env ? std::atof(env) : 3.0;
  // SAR_TOUCH_SOAK_KINDS (kinds, comma-separated) plays only those episodes: for debugging.
  const char* only_kinds = std::getenv("SAR_TOUCH_SOAK_KINDS");
  const std::string played = only_kinds && *only_kinds ? "," + std::string(only_kinds) + "," : "";
  const char* kinds[] = {"reach", "hover", "bench", "part", "palm", "forearm"};
  ASSERT_TRUE(played.empty() ||
              std::any_of(std::begin(kinds),
                          std::end(kinds),
                          [&](const char* k) { return played.find("," + std::string(k) + ",") != std::string::npos; }))
      << "SAR_TOUCH_SOAK_KINDS names no episode kind: " << only_kinds;
  std::mt19937 rng(1512);
  std::uniform_real_distribution<double> u(0, 1);
  auto in = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  const Eigen::Vector3d start(0.0, -0.18, 0.12);  // the operator's hand, resting in front
  struct PartPath {
    std::string name;
    std::vector<std::pair<double, Pose>> keys;  // (t, pose); away before the first, after the last
  };
  auto pose_at = [](const PartPath& p, double t) {
    if (p.keys.empty() || t < p.keys.front().first || t > p.keys.back().first) return BusyBench::Away();
    for (size_t i = 1; i < p.keys.size(); ++i) {
      if (t > p.keys[i].first) continue;
      const auto& [t0, a] = p.keys[i - 1];
      const auto& [t1, c] = p.keys[i];
      const double f = t1 > t0 ? (t - t0) / (t1 - t0) : 1.0;
      return Pose(a.rotation().slerp(f, c.rotation()), a.translation() + f * (c.translation() - a.translation()));
    }
    return p.keys.back().second;
  };
  std::map<std::string, int> events, episodes, most_points, most_guard;  // (not vacuous: what the boxes saw)
  std::map<std::string, double> seconds;
  std::vector<double> pad_errors;                      // "bench": the pad's estimate from its truth
  std::vector<std::pair<double, double>> tip_outside;  // "bench": (true, estimated) outside the box
  double t = 0;
  while (t < minutes * 60) {
    std::string kind = kinds[static_cast<size_t>(u(rng) * 6) % 6];
    while (!played.empty() && played.find("," + kind + ",") == std::string::npos)
      kind = kinds[static_cast<size_t>(u(rng) * 6) % 6];
    const Region& button = row[static_cast<size_t>(u(rng) * 5) % 5];
    const Eigen::Vector3d c = button.workbench_from_region.translation();
    std::vector<rig::HandKeyframe> hand;
    PartPath part;
    std::optional<Eigen::Vector2d> pad_truth;  // "bench": where the pad rests, from .. to
    double pad_from = 0, pad_to = 0;
    double t_end = t;
    auto move = [&](const Eigen::Vector3d& to, double speed) {  // the fingertip, at that speed
      const Eigen::Vector3d from = hand.empty() ? start : hand.back().fingertip;
      if (hand.empty()) hand.push_back({t, start});
      t_end += std::max((to - from).norm() / speed, 0.05);
      hand.push_back({t_end, to});
    };
    auto stay = [&](double s) {
      t_end += s;
      hand.push_back({t_end, hand.back().fingertip});
    };
    const double f_r = in(0.006, 0.010), f_tilt = in(0, 60), f_az = in(-60, 60);
    bench.sim.SetFinger(f_r, f_tilt, f_az);
    if (kind == "reach" || kind == "forearm") {
      const double h = in(0.015, 0.06), speed = in(0.25, 0.6);
      const Eigen::Vector3d far(in(-0.2, 0.2), in(0.16, 0.28), 0.002);
      move({c.x(), c.y(), h}, speed);
      move({far.x(), far.y(), h}, speed);
      move(far, 0.1);
      const double t_down = t_end;
      stay(kind == "reach" ? in(0.5, 2.5) : in(2, 6));
      if (kind == "forearm") {
        // The forearm follows the reach: along it, over the button, its underside 1-5 cm up.
        const Eigen::Vector3d elbow(c.x() + in(-0.01, 0.01), -0.09, in(0.01, 0.05));
        const double yaw = M_PI / 2 + std::atan2(far.x() - c.x(), far.y() - elbow.y()) * -1;
        const Pose lying(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())), elbow);
        const Pose coming(lying.rotation(), elbow + Eigen::Vector3d(0, -0.15, 0.03));
        part = {"forearm", {{t, coming}, {t_down, lying}, {t_end, lying}, {t_end + 0.5, coming}}};
      }
      move({far.x(), far.y(), h}, 0.1);
      move(start, speed);
    } else if (kind == "hover") {
      const double h = in(0.05, 0.08);
      move({c.x(), c.y() - 0.03, h + 0.03}, 0.3);
      move({c.x(), c.y(), h}, 0.1);
      const double hold = in(0.5, 3.0);
      for (double s = 0; s < hold; s += 0.25)
        move({c.x() + in(-0.003, 0.003), c.y() + in(-0.003, 0.003), h + in(-0.003, 0.003)}, 0.02);
      move(start, 0.3);
    } else if (kind == "bench") {
      const double a = in(0, 2 * M_PI), r = in(0.02, 0.05);
      const Eigen::Vector2d pad = c.head<2>() + r * Eigen::Vector2d(std::cos(a), std::sin(a));
      const Eigen::Vector2d end = EndForPad(pad.x(), pad.y(), f_r, f_tilt, f_az);
      const Eigen::Vector3d at(end.x(), end.y(), 0.002);
      move(at + Eigen::Vector3d(0, -0.02, 0.04), 0.3);
      move(at, 0.1);
      pad_truth = pad, pad_from = t_end;
      stay(in(0.5, 3.0));
      pad_to = t_end;
      move(at + Eigen::Vector3d(0, 0, 0.05), 0.1);
      move(start, 0.3);
    } else {
      // The block or the palm beside the button: its edge 1-3 cm (block) or 2-8 mm (palm) from
      // the button's, on any side but the strip's.
      const bool palm = kind == "palm";
      const double a = in(-M_PI, 0.2 * M_PI);  // not behind the button, where the strip is
      const double gap = palm ? in(0.002, 0.008) : in(0.01, 0.03);
      const double reach = 0.0075 + gap + (palm ? 0.047 : 0.03 * std::sqrt(2.0));
      const Eigen::Vector3d at = c + reach * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
      const Eigen::Quaterniond yaw(Eigen::AngleAxisd(in(0, M_PI), Eigen::Vector3d::UnitZ()));
      const double up = palm ? in(0.01, 0.03) : in(0.02, 0.04);
      const double t_in = t + in(0.6, 1.2), t_rest = t_in + 0.3, t_up = t_rest + in(2, 6);
      part = {palm ? "palm" : "block",
              {{t, Pose(yaw, at + Eigen::Vector3d(0, -0.2, up))},
               {t_in, Pose(yaw, at + Eigen::Vector3d(0, 0, up))},
               {t_rest, Pose(yaw, at)},
               {t_up, Pose(yaw, at)},
               {t_up + 0.3, Pose(yaw, at + Eigen::Vector3d(0, 0, up))},
               {t_up + 1.0, Pose(yaw, at + Eigen::Vector3d(0, -0.2, up))}}};
      t_end = t_up + 1.0;
      hand.clear();  // the finger is part of the palm, or holds the block (not drawn)
    }
    bench.sim.SetHand(hand);
    const double idle = in(0.5, 2.0);
    int n = 0;
    for (double s = t; s < t_end + idle; s += 1.0 / kFps) {
      if (!part.name.empty()) bench.sim.SetPartPose(part.name, pose_at(part, s));
      for (const TouchEvent& e : d.Process(bench.sim.RenderDepth(s, bench.frame++, &only))) {
        ++n;
        std::cout << "[ false    ] " << kind << " near " << button.name << ": an event on " << e.region << " at "
                  << e.time_s << " s; finger radius " << f_r * 1000 << " mm, tilt " << f_tilt << " deg from " << f_az
                  << " deg";
        if (pad_truth)
          std::cout << ", its pad " << (*pad_truth - c.head<2>()).transpose() * 1000 << " mm from the button's centre";
        std::cout << "\n";
      }
      for (const auto& [name, r] : d.reports()) {
        if (pad_truth && name == button.name && r.pad && s >= pad_from && s <= pad_to) {
          pad_errors.push_back((r.pad->head<2>() - *pad_truth).norm());
          const Eigen::Vector2d off = (*pad_truth - c.head<2>()).cwiseAbs();
          tip_outside.emplace_back(std::max(off.x(), off.y()) - 0.0075 - 0.003, r.tip_outside_m);
        }
        most_points[kind] = std::max(most_points[kind], r.points);
        most_guard[kind] = std::max(most_guard[kind], r.guard_points);
      }
    }
    if (!part.name.empty()) bench.sim.SetPartPose(part.name, BusyBench::Away());
    events[kind] += n;
    ++episodes[kind];
    seconds[kind] += t_end + idle - t;
    t = t_end + idle;
  }
  int total = 0;
  std::cout << "[ figures  ] " << t / 60 << " min of ordinary work near the buttons:";
  for (const auto& [kind, n] : episodes) {
    std::cout << " " << kind << " " << n << " (" << seconds[kind] << " s, " << events[kind] << " events, at most "
              << most_points[kind] << " points in a box, " << most_guard[kind] << " in its ring)";
    total += events[kind];
  }
  std::cout << "; " << total << " false events, " << total / (t / 3600) << " per hour\n";
  if (!pad_errors.empty()) {
    std::sort(pad_errors.begin(), pad_errors.end());
    int beside = 0, read_inside = 0;  // pads more than 3 mm outside the box; read within 5 mm of it
    for (const auto& [truth, estimate] : tip_outside) {
      beside += truth > 0.003;
      read_inside += truth > 0.003 && estimate <= 0.005;
    }
    std::cout << "[ figures  ] pads on the bench beside a button: the estimate off by median "
              << pad_errors[pad_errors.size() / 2] * 1000 << " mm, p95 "
              << pad_errors[pad_errors.size() * 95 / 100] * 1000 << " mm (" << pad_errors.size() << " frames); of "
              << beside << " frames with the pad over 3 mm outside the box, " << read_inside
              << " read within 5 mm of it\n";
  }
  EXPECT_EQ(total, 0);
}

TEST(TouchOptions, LoadedFromYamlAndChecked) {
  const TouchOptions o = LoadTouchOptions(YamlNode::Parse("min_points: 30\ndwell_s: 0.4\n", "t.yaml"));
  EXPECT_EQ(o.min_points, 30);
  EXPECT_DOUBLE_EQ(o.dwell_s, 0.4);
  EXPECT_THROW(LoadTouchOptions(YamlNode::Parse("min_pionts: 3\n", "t.yaml")), InputError);
  EXPECT_THROW(LoadTouchOptions(YamlNode::Parse("min_height_m: 0.2\n", "t.yaml")), InputError);
  try {
    LoadTouchOptions(YamlNode::Parse("dwell_s: 0.3\nseek_step: 2\n", "t.yaml"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().line, 2);
    EXPECT_EQ(e.where().key, "seek_step");
    EXPECT_EQ(e.message(), "seek_step must be above 0 and below 1 (got 2)");
  }
  std::string why;
  TouchOptions bad;
  bad.min_points = 0;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_EQ(why, "min_points must be at least 1 (got 0)");
}

}  // namespace
}  // namespace sar::touch
