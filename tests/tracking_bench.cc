// Side by side on the same simulated frames: this project's part search and tracking update
// against PCL's pipelines set up fairly (tests/pcl_stock.h: the alignment tutorial, the seed's
// SIFT + FPFH + SAC-IA, point-to-plane ICP at our stopping rule). Prints success, errors, times
// and the ratios. Usage: tracking_bench [poses per part, default 12] [depth profile: ideal, basic,
// structured_light, tof; default: the rig file's]; tracking_bench tune [poses per part, default 5]
// [profile] searches PCL's settings for these parts (Tune, below).
#include <algorithm>
#include <cstdio>
#include <functional>
#include <random>
#include <string>

#include "pcl_stock.h"
#include "sar/assets/mesh.h"
#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/tracking.h"

using namespace sar;
using namespace sar::registration;
using namespace sar::tracking;
using sar::bench::AlignPclSearch;
using sar::bench::RefinePclIcp;

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double AngleDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.RotationMatrix().transpose() * b.RotationMatrix()).angle() * 180 / M_PI;
}

struct Tally {
  int ok = 0, n = 0;
  std::vector<double> mm, deg, ms;
  void Add(bool valid, const Pose& est, const Pose& truth, const Eigen::Vector3d& c, double seconds) {
    ++n;
    ms.push_back(1000 * seconds);
    if (!valid) return;
    const double e = (est * c - truth * c).norm(), r = AngleDeg(est, truth);
    if (e < 0.005 && r < 5) ++ok, mm.push_back(1000 * e), deg.push_back(r);
  }
  void Print(const char* what) const {
    std::printf(
        "  %-34s %3d/%-3d found   error %5.2f mm %5.2f deg median, %5.2f mm %5.2f deg p95   %8.2f ms median, "
        "%8.2f ms p95\n",
        what,
        ok,
        n,
        Median(mm),
        Median(deg),
        Percentile(mm, 0.95),
        Percentile(deg, 0.95),
        Median(ms),
        Percentile(ms, 0.95));
  }
};

struct Part {
  std::string name, path;
  Pose upright;
};

std::vector<Part> BenchParts() {
  const std::string src = SAR_SOURCE_DIR;
  const std::string bunny = "/usr/share/doc/opencv-doc/examples/viz/data/bunny.ply";
  const double bunny_min = LoadMesh(bunny).Bounds().min().y();
  return {{"housing", src + "/content/demo/gearbox_housing.glb", Pose()},
          {"gearbox", src + "/content/demo/parts/gearbox_assembled.glb", Pose()},
          {"bunny",
           bunny,
           Pose(Eigen::Quaterniond::Identity(), {0, 0, -bunny_min}) * Pose::FromEulerXyz(M_PI / 2, 0, 0, {0, 0, 0})}};
}

// PCL's search as tuned for these parts by `tracking_bench tune 20` on the structured-light twin
// (on poses of its own, not the benchmark's; docs/tracking.md lists its run): the "PCL tuned"
// row. Of 60 poses the tutorial's settings scaled found 35, these 41: a 6 mm leaf, similarity 0.8,
// correspondences within one leaf (one pass over leaf, normals, FPFH radius, similarity and
// correspondence distance). The second pass (`tracking_bench tune2 20`) over the inlier fraction,
// the randomness and the iterations kept a randomness of 10: 46 of 60 where 5 found 34-38 (the
// same settings found 46 and 38 in one run: the draws' noise is several poses).
sar::bench::PclTuning TunedForTheseParts() {
  sar::bench::PclTuning t;
  t.leaf_m = 0.006;
  t.similarity = 0.8f;
  t.correspondence_leaves = 1.0;
  t.randomness = 10;
  return t;
}

// `tracking_bench tune [poses per part] [profile]`: what a competent user does with PCL's search
// on these parts. On poses of its own (another random seed than the benchmark's), it starts from
// the tutorial's settings with the radii scaled to the part, and changes one setting at a time
// through a list of values, keeping a change when more poses are found, or as many faster; two
// passes over all the settings. Prints each step and the settings it ends with. PCL's RANSAC
// draws differ from run to run: on 5 poses per part the same settings found 7 and 9 of 15, so a
// tuning worth the name needs 20 or more per part. Its result is the benchmark's "PCL tuned" row.
// `tracking_bench tune2 [poses per part] [profile]` is the second pass: from the tuned settings,
// over the settings the first run did not reach (inlier fraction, randomness, iterations).
int Tune(int poses, const std::string& profile, bool second_pass) {
  auto platform = gfx::CreatePlatform();
  struct Case {
    std::shared_ptr<const Model> model;
    Cloud scene;
    Pose truth;
  };
  std::vector<Case> cases;
  TrackerOptions o;
  for (const Part& part : BenchParts()) {
    rig::Rig rig = rig::LoadRig("sim");
    if (!profile.empty() && !rig.depth.ApplyProfile(profile)) return 1;
    rig = devices::Calibrated(rig);
    rig.scene.hand.clear();
    rig.scene.parts = {rig::SimPart{"part", part.path, 1.0, {0.6, 0.6, 0.62}, Pose()}};
    sim::Simulator sim(rig, *platform);
    o.model.up_in_model = registration::ModelOptions::UpFrom(part.upright);
    const auto model = Model::Prepare(LoadMesh(part.path), 1.0, o.model);
    Preprocessor pre(rig.depth.intrinsics, rig.depth.workbench_from_device, o.preprocess);
    std::mt19937 rng(23);  // not the benchmark's poses
    std::uniform_real_distribution<double> ux(-0.12, 0.12), uy(0.10, 0.30), yaw(-M_PI, M_PI);
    for (int i = 0; i < poses; ++i) {
      const Pose truth = Pose::FromEulerXyz(0, 0, yaw(rng), {ux(rng), uy(rng), 0}) * part.upright;
      sim.SetPartPose("part", truth);
      DepthFrame frame = sim.RenderDepth(0.0, 7000 + static_cast<uint64_t>(i));
      devices::CorrectDepth(rig, &frame);
      Cloud scene = pre.Run(frame);
      EstimateNormals(
          &scene, o.preprocess.normal_radius_m, rig.depth.workbench_from_device.translation().cast<float>());
      cases.push_back({model, std::move(scene), truth});
    }
  }
  struct Score {
    int found = 0;
    double ms = 0;
    bool Better(const Score& b) const { return found > b.found || (found == b.found && ms < 0.97 * b.ms); }
  };
  const auto evaluate = [&](const sar::bench::PclTuning& t) {
    Tally all;
    std::shared_ptr<const Model> last;
    std::shared_ptr<sar::bench::PclModel> pm;
    for (const Case& k : cases) {
      if (k.model != last) pm = sar::bench::PreparePclModel(*k.model, t.For(k.model->bounds().sizes().norm()));
      last = k.model;
      const AlignReport r = AlignPclSearch(*pm, *k.model, k.scene, o.align);
      all.Add(r.success, r.target_from_model, k.truth, k.model->bounds().center().cast<double>(), r.seconds);
    }
    return Score{all.ok, Median(all.ms)};
  };
  using sar::bench::PclTuning;
  struct Knob {
    const char* name;
    std::vector<double> values;
    std::function<void(PclTuning&, double)> set;
  };
  const std::vector<Knob> knobs = {
      {"leaf_m", {0.003, 0.004, 0.005, 0.006}, [](PclTuning& t, double v) { t.leaf_m = v; }},
      {"normal_leaves", {2, 3}, [](PclTuning& t, double v) { t.normal_leaves = v; }},
      {"feature_fraction", {0.08, 0.12, 0.16, 0.24}, [](PclTuning& t, double v) { t.feature_fraction = v; }},
      {"similarity", {0.9, 0.8, 0.7}, [](PclTuning& t, double v) { t.similarity = static_cast<float>(v); }},
      {"correspondence_leaves", {1.0, 1.5, 2.5}, [](PclTuning& t, double v) { t.correspondence_leaves = v; }},
      {"inlier_fraction",
       {0.25, 0.15, 0.10},
       [](PclTuning& t, double v) { t.inlier_fraction = static_cast<float>(v); }},
      {"randomness", {2, 5, 10}, [](PclTuning& t, double v) { t.randomness = static_cast<int>(v); }},
      {"iterations", {5000, 10000, 20000, 50000}, [](PclTuning& t, double v) { t.iterations = static_cast<int>(v); }}};
  PclTuning best = second_pass ? TunedForTheseParts() : PclTuning();
  Score best_score = evaluate(best);
  std::printf("tune: %zu poses (%d per part); %s: %d found, %.0f ms median\n",
              cases.size(),
              poses,
              second_pass ? "the tuned settings" : "the tutorial's settings scaled",
              best_score.found,
              best_score.ms);
  for (int pass = 0; pass < (second_pass ? 1 : 2); ++pass) {
    for (const Knob& knob : knobs) {
      const std::string name = knob.name;
      if (second_pass && name != "inlier_fraction" && name != "randomness" && name != "iterations") continue;
      for (const double v : knob.values) {
        PclTuning t = best;
        knob.set(t, v);
        const Score s = evaluate(t);
        const bool kept = s.Better(best_score);
        std::printf("  pass %d  %-22s %-8g %2d found  %7.0f ms%s\n",
                    pass + 1,
                    knob.name,
                    v,
                    s.found,
                    s.ms,
                    kept ? "  kept" : "");
        std::fflush(stdout);
        if (kept) best = t, best_score = s;
      }
    }
  }
  std::printf("tuned: %d of %zu found, %.0f ms median; for a 20 cm part: %s\n",
              best_score.found,
              cases.size(),
              best_score.ms,
              best.For(0.2).Describe().c_str());
  std::printf(
      "PclTuning: leaf_m %g, normal_leaves %g, feature_fraction %g, iterations %d, randomness %d, "
      "similarity %g, correspondence_leaves %g, inlier_fraction %g\n",
      best.leaf_m,
      best.normal_leaves,
      best.feature_fraction,
      best.iterations,
      best.randomness,
      best.similarity,
      best.correspondence_leaves,
      best.inlier_fraction);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && (std::string(argv[1]) == "tune" || std::string(argv[1]) == "tune2")) {
    return Tune(
        argc > 2 ? std::max(1, std::atoi(argv[2])) : 5, argc > 3 ? argv[3] : "", std::string(argv[1]) == "tune2");
  }
  const int poses = argc > 1 ? std::max(1, std::atoi(argv[1])) : 12;
  // The depth sensor's profile (docs/rig.md): structured_light (the default rig), basic, tof, ideal.
  // Without one, the rig file's own keys (SAR_CONTENT_DIR/sim/rig.yaml) hold.
  const std::string profile = argc > 2 ? argv[2] : "";
  const std::vector<Part> parts = BenchParts();
  auto platform = gfx::CreatePlatform();
  Tally ours_all, stock_all, tuned_all, ours_track_all, stock_track_all, iss_all, seed_all;
  std::printf(
      "tracking_bench: %d random poses per part, simulated Kinect-class sensor of the rig file, "
      "profile %s\n",
      poses,
      profile.empty() ? "of the rig file" : profile.c_str());
  for (const Part& part : parts) {
    rig::Rig rig = rig::LoadRig("sim");
    if (!profile.empty() && !rig.depth.ApplyProfile(profile)) {
      std::fprintf(
          stderr, "tracking_bench: unknown profile '%s' (ideal, basic, structured_light, tof)\n", profile.c_str());
      return 1;
    }
    rig = devices::Calibrated(rig);  // the runtime believes the calibration made on this twin
    rig.scene.hand.clear();
    rig.scene.parts = {rig::SimPart{"part", part.path, 1.0, {0.6, 0.6, 0.62}, Pose()}};
    sim::Simulator sim(rig, *platform);
    TrackerOptions o;
    o.model.up_in_model = registration::ModelOptions::UpFrom(part.upright);
    const auto model = Model::Prepare(LoadMesh(part.path), 1.0, o.model);
    TrackerOptions o_voxel = o;  // the other keypoints (ISS is the default), measured on the same frames
    o_voxel.model.iss_keypoints = false;
    const auto model_voxel = Model::Prepare(LoadMesh(part.path), 1.0, o_voxel.model);
    const Eigen::Vector3d c = model->bounds().center().cast<double>();
    // PCL's model, prepared outside the timer as ours is: the tutorial's 5 mm VoxelGrid leaf
    // (our inlier distance and keypoint spacing, for parts of 10-25 cm).
    const auto pcl_model = sar::bench::PreparePclModel(*model, sar::bench::PclTutorialSettings());
    const auto pcl_tuned =
        sar::bench::PreparePclModel(*model, TunedForTheseParts().For(model->bounds().sizes().norm()));
    Preprocessor pre(rig.depth.intrinsics, rig.depth.workbench_from_device, o.preprocess);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> ux(-0.12, 0.12), uy(0.10, 0.30), yaw(-M_PI, M_PI), small(-1, 1);
    Tally ours, stock, tuned, ours_track, stock_track, iss, seed;
    for (int i = 0; i < poses; ++i) {
      const Pose truth = Pose::FromEulerXyz(0, 0, yaw(rng), {ux(rng), uy(rng), 0}) * part.upright;
      sim.SetPartPose("part", truth);
      DepthFrame frame = sim.RenderDepth(0.0, static_cast<uint64_t>(i));
      devices::CorrectDepth(rig, &frame);  // as the runtime's depth source does
      Cloud scene = pre.Run(frame);
      EstimateNormals(
          &scene, o.preprocess.normal_radius_m, rig.depth.workbench_from_device.translation().cast<float>());
      const AlignReport a = AlignGlobal(*model, scene, o.align, o.refine);
      ours.Add(a.success, a.target_from_model, truth, c, a.seconds);
      const AlignReport ai = AlignGlobal(*model_voxel, scene, o.align, o.refine);
      iss.Add(ai.success, ai.target_from_model, truth, c, ai.seconds);
      const AlignReport b = AlignPclSearch(*pcl_model, *model, scene, o.align);
      stock.Add(b.success, b.target_from_model, truth, c, b.seconds);
      const AlignReport bt = AlignPclSearch(*pcl_tuned, *model, scene, o.align);
      tuned.Add(bt.success, bt.target_from_model, truth, c, bt.seconds);
      const AlignReport sd = sar::bench::AlignSeedPipeline(*pcl_model, *model, scene, o.align);
      seed.Add(sd.success, sd.target_from_model, truth, c, sd.seconds);
      // Tracking update: from the last frame's pose, 3 mm and 2 degrees off.
      const Pose last =
          Pose::FromEulerXyz(0, 0, small(rng) * 2 * M_PI / 180, {0.003 * small(rng), 0.003 * small(rng), 0}) * truth;
      const AlignReport t1 = RefineIcp(*model, scene, last, o.track, o.align);
      ours_track.Add(t1.success, t1.target_from_model, truth, c, t1.seconds);
      const AlignReport t2 = RefinePclIcp(*pcl_model, *model, scene, last, o.track, o.align);
      stock_track.Add(t2.success, t2.target_from_model, truth, c, t2.seconds);
    }
    std::printf("%s (scene downsampled to about %zu points; model %zu points, %zu keypoints; %zu SIFT keypoints)\n",
                part.name.c_str(),
                static_cast<size_t>(o.preprocess.target_points),
                model->points().size(),
                model->keypoint_count(),
                sar::bench::SiftKeypointCount(*pcl_model));
    ours.Print("initial alignment, this project");
    iss.Print("  the same, one keypoint per voxel");
    stock.Print("initial alignment, PCL tutorial");
    tuned.Print("initial alignment, PCL tuned");
    seed.Print("initial alignment, seed (SIFT, SAC-IA)");
    ours_track.Print("tracking update, this project");
    stock_track.Print("tracking update, PCL ICP, plane");
    const std::pair<Tally*, const Tally*> sums[] = {{&ours_all, &ours},
                                                    {&iss_all, &iss},
                                                    {&stock_all, &stock},
                                                    {&tuned_all, &tuned},
                                                    {&seed_all, &seed},
                                                    {&ours_track_all, &ours_track},
                                                    {&stock_track_all, &stock_track}};
    for (const auto& [all, one] : sums) {
      all->ok += one->ok, all->n += one->n;
      all->mm.insert(all->mm.end(), one->mm.begin(), one->mm.end());
      all->deg.insert(all->deg.end(), one->deg.begin(), one->deg.end());
      all->ms.insert(all->ms.end(), one->ms.begin(), one->ms.end());
    }
  }
  std::printf("all parts\n");
  ours_all.Print("initial alignment, this project");
  iss_all.Print("  the same, one keypoint per voxel");
  stock_all.Print("initial alignment, PCL tutorial");
  tuned_all.Print("initial alignment, PCL tuned");
  seed_all.Print("initial alignment, seed (SIFT, SAC-IA)");
  ours_track_all.Print("tracking update, this project");
  stock_track_all.Print("tracking update, PCL ICP, plane");
  std::printf(
      "ratios (PCL / this project, median time): initial alignment %.1fx (PCL tuned %.1fx), tracking update "
      "%.1fx\n",
      Median(stock_all.ms) / Median(ours_all.ms),
      Median(tuned_all.ms) / Median(ours_all.ms),
      Median(stock_track_all.ms) / Median(ours_track_all.ms));
  const sar::bench::PclTuning t = TunedForTheseParts();
  std::printf(
      "PCL tuned: leaf %g m, normals %g leaves, FPFH radius %g x the part's diagonal, %d iterations, randomness %d, "
      "similarity %g, correspondences %g leaves, inlier fraction %g\n",
      t.leaf_m,
      t.normal_leaves,
      t.feature_fraction,
      t.iterations,
      t.randomness,
      t.similarity,
      t.correspondence_leaves,
      t.inlier_fraction);
  return 0;
}
