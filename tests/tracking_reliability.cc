// Does the tracker's confidence predict its error? On the simulated rig (the runtime believing
// its calibration, the twin's true part poses as ground truth), each part is laid at random poses
// on the bench; the tracker searches for it, tracks it through a small move, then once more with a
// hand over it (kept apart: the curves of the occluded updates come last). Every estimate
// is kept, accepted or not (the acceptance thresholds lowered to let them through), with its
// inlier fraction, its coverage and its confidence (their product), and its error: the mean
// distance of the model's points from where they truly are (ADD; ADD-S, to the nearest true
// point, for a part with a symmetry). Prints, per bin of each score, how many estimates fall in
// it and how many are more than 5 mm off, and the lowest publish threshold at which at most
// 0.5 % of the published estimates are.
// Usage: tracking_reliability [poses per part, default 40] [depth profile, or - for the rig
//        file's] [seed of the poses, default 23: the threshold was chosen on these; another tests it]
#include <algorithm>
#include <cstdio>
#include <functional>
#include <random>
#include <string>

#include "sar/assets/mesh.h"
#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/tracking.h"

using namespace sar;
using namespace sar::tracking;

namespace {

struct Sample {
  std::string part;
  bool search = true;      ///< a search from nothing (else a tracking update)
  bool occluded = false;   ///< a tracking update with a hand over the part
  bool found = false;      ///< the tracker returned a pose at all
  bool published = false;  ///< ... and the default thresholds accept it
  double confidence = 0, inliers = 0, coverage = 0, rmse_mm = 0, error_mm = 0;
};

// ADD (or ADD-S): the mean distance of the model's points under `est` from the same points under
// `truth` (or from the nearest of them).
double ModelError(const std::vector<Eigen::Vector3f>& points, const Pose& est, const Pose& truth, bool symmetric) {
  std::vector<Eigen::Vector3d> t;
  t.reserve(points.size());
  for (const auto& p : points) t.push_back(truth * p.cast<double>());
  double sum = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d e = est * points[i].cast<double>();
    if (!symmetric) {
      sum += (e - t[i]).norm();
      continue;
    }
    double best = 1e9;
    for (const auto& q : t) best = std::min(best, (e - q).squaredNorm());
    sum += std::sqrt(best);
  }
  return points.empty() ? 0 : sum / points.size();
}

}  // namespace

int main(int argc, char** argv) {
  const int poses = argc > 1 ? std::max(1, std::atoi(argv[1])) : 40;
  const std::string profile = argc > 2 && std::string(argv[2]) != "-" ? argv[2] : "";
  const unsigned seed = argc > 3 ? static_cast<unsigned>(std::atoi(argv[3])) : 23;  // another: held-out poses
  const std::string src = SAR_SOURCE_DIR;
  struct Part {
    std::string name, path;
    double scale;
    Pose upright;
    bool symmetric;
  };
  const std::string bunny = "/usr/share/doc/opencv-doc/examples/viz/data/bunny.ply";
  const std::string spider = "/usr/share/assimp/models/STL/Spider_binary.stl";
  const double bunny_min = LoadMesh(bunny).Bounds().min().y();
  // The spider (assimp's test model): thin legs, about 12 cm across once scaled.
  const Mesh spider_mesh = LoadMesh(spider);
  const double spider_scale = 0.12 / spider_mesh.Bounds().sizes().head<2>().maxCoeff();
  const double spider_min = spider_mesh.Bounds().min().z() * spider_scale;
  const std::vector<Part> parts = {
      {"housing", src + "/content/demo/gearbox_housing.glb", 1.0, Pose(), false},
      {"gearbox", src + "/content/demo/parts/gearbox_assembled.glb", 1.0, Pose(), false},
      {"bunny",
       bunny,
       1.0,
       Pose(Eigen::Quaterniond::Identity(), {0, 0, -bunny_min}) * Pose::FromEulerXyz(M_PI / 2, 0, 0, {0, 0, 0}),
       false},
      {"cover (plate on 4 posts, a breather: nearly 90 deg symmetric)",
       src + "/content/demo/parts/cover.glb",
       1.0,
       Pose(),
       true},
      {"shaft (turned: a symmetry)", src + "/content/demo/parts/shaft.glb", 1.0, Pose(), true},
      {"spider (thin legs)", spider, spider_scale, Pose(Eigen::Quaterniond::Identity(), {0, 0, -spider_min}), false}};
  auto platform = gfx::CreatePlatform();
  std::vector<Sample> samples;
  std::printf("tracking_reliability: %d random poses per part (seed %u), depth profile %s\n",
              poses,
              seed,
              profile.empty() ? "of the rig file" : profile.c_str());
  for (const Part& part : parts) {
    rig::Rig rig = rig::LoadRig("sim");
    if (!profile.empty() && !rig.depth.ApplyProfile(profile)) {
      std::fprintf(stderr, "tracking_reliability: unknown profile '%s'\n", profile.c_str());
      return 1;
    }
    rig = devices::Calibrated(rig);  // the runtime believes the calibration made on this twin
    rig.scene.hand.clear();
    rig.scene.parts = {rig::SimPart{"part", part.path, part.scale, {0.6, 0.6, 0.62}, Pose()}};
    sim::Simulator sim(rig, *platform);
    const auto read_depth = [&](uint64_t index) {  // as the runtime's depth source reads the sensor
      DepthFrame f = sim.RenderDepth(0.0, index);
      devices::CorrectDepth(rig, &f);
      return f;
    };
    const TrackerOptions defaults;
    TrackerOptions o = defaults;  // let every estimate through, to see what the thresholds would do
    o.align.min_inlier_fraction = 0.05;
    o.align.max_rmse_m = 0.02;
    o.track_min_inlier_fraction = 0.05;
    o.search_min_confidence = 0;
    o.support_tolerance_m = 1.0;
    o.model.up_in_model = registration::ModelOptions::UpFrom(part.upright);
    const auto model = registration::Model::Prepare(LoadMesh(part.path), part.scale, o.model);
    const std::vector<Eigen::Vector3f>& points = model->points();
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> ux(-0.12, 0.12), uy(0.10, 0.30), yaw(-M_PI, M_PI), small(-1, 1);
    std::mt19937 hand_rng(seed + 1000);  // the hand's own draws: the poses stay those of `seed`
    const auto record = [&](const PoseEstimate& e, const Pose& truth, bool search, bool occluded = false) {
      Sample s;
      s.part = part.name;
      s.search = search;
      s.occluded = occluded;
      s.found = e.valid;
      s.confidence = e.confidence;
      s.inliers = e.inlier_fraction;
      s.coverage = e.coverage;
      s.rmse_mm = e.rmse_m * 1000;
      if (e.valid) s.error_mm = 1000 * ModelError(points, e.workbench_from_part, truth, part.symmetric);
      const double min_fraction = search ? defaults.align.min_inlier_fraction : defaults.track_min_inlier_fraction;
      // What the tracker with its default thresholds would publish.
      s.published = e.valid && e.inlier_fraction >= min_fraction && e.rmse_m <= defaults.align.max_rmse_m &&
                    (!search || e.confidence >= defaults.search_min_confidence);
      samples.push_back(s);
    };
    for (int i = 0; i < poses; ++i) {
      const Pose truth = Pose::FromEulerXyz(0, 0, yaw(rng), {ux(rng), uy(rng), 0}) * part.upright;
      sim.SetPartPose("part", truth);
      PartTracker tracker(model, rig.depth.intrinsics, rig.depth.workbench_from_device, o);
      record(tracker.Update(read_depth(static_cast<uint64_t>(2 * i))), truth, true);
      // The part nudged (2 mm, 1 degree): a tracking update from the found pose.
      const Pose moved =
          Pose::FromEulerXyz(0, 0, small(rng) * M_PI / 180, {0.002 * small(rng), 0.002 * small(rng), 0}) * truth;
      sim.SetPartPose("part", moved);
      const bool search_published = samples.back().published;
      if (tracker.last().valid) {
        record(tracker.Update(read_depth(static_cast<uint64_t>(2 * i + 1))), moved, false);
        samples.back().published = samples.back().published && search_published;  // none without the search
      }
      // Then a hand over it: a 25 mm wide arm from the operator's side, tilted 40 degrees, its
      // end 2-6 cm above the part's centre and up to 3 cm beside it; a tracking update under it.
      if (tracker.last().valid) {
        const bool tracked_published = samples.back().published;
        const Eigen::Vector3d c = moved * model->bounds().center().cast<double>();
        sim.SetFinger(0.025, 40, 0);
        sim.SetHand(
            {{0.0,
              c + Eigen::Vector3d(0.03 * small(hand_rng), 0.03 * small(hand_rng), 0.04 + 0.02 * small(hand_rng))}});
        record(tracker.Update(read_depth(static_cast<uint64_t>(2 * poses + i))), moved, false, true);
        samples.back().published = samples.back().published && tracked_published;
        sim.SetHand({});
      }
    }
  }
  // Per part: found, published, and published more than 5 mm off.
  std::printf("\n%-42s %9s %9s %11s %12s %12s\n", "part", "searches", "found", "published", "pub. >5 mm", "median mm");
  std::vector<std::string> names;
  for (const Sample& s : samples)
    if (std::find(names.begin(), names.end(), s.part) == names.end()) names.push_back(s.part);
  for (const std::string& n : names) {
    int searches = 0, found = 0, published = 0, wrong = 0;
    std::vector<double> err;
    for (const Sample& s : samples) {
      if (s.part != n || !s.search) continue;
      ++searches, found += s.found;
      if (s.published) ++published, wrong += s.error_mm > 5, err.push_back(s.error_mm);
    }
    std::printf("%-42s %9d %9d %11d %12d %12.2f\n", n.c_str(), searches, found, published, wrong, Percentile(err, 0.5));
  }
  // The reliability curve: per bin of a score, over every estimate that had a pose.
  const auto curve = [&](const char* what, const std::function<double(const Sample&)>& score, bool occluded = false) {
    std::printf("\n%-12s   estimates   >5 mm off   share off   median error mm\n", what);
    for (int b = 0; b < 10; ++b) {
      const double lo = b / 10.0, hi = (b + 1) / 10.0;
      int n = 0, off = 0;
      std::vector<double> err;
      for (const Sample& s : samples) {
        if (!s.found || s.occluded != occluded || score(s) < lo || (score(s) >= hi && b < 9)) continue;
        ++n, off += s.error_mm > 5, err.push_back(s.error_mm);
      }
      std::printf("%.1f-%.1f        %9d   %9d   %8.1f %%   %10.2f\n",
                  lo,
                  hi,
                  n,
                  off,
                  n ? 100.0 * off / n : 0.0,
                  Percentile(err, 0.5));
    }
  };
  curve("inliers", [](const Sample& s) { return s.inliers; });
  curve("coverage", [](const Sample& s) { return s.coverage; });
  curve("confidence", [](const Sample& s) { return s.confidence; });
  std::printf("\nestimates more than 5 mm off:\n");
  for (const Sample& s : samples) {
    if (!s.found || s.error_mm <= 5) continue;
    std::printf("  %-42s %-8s inliers %.2f, coverage %.2f, RMSE %.2f mm, error %.1f mm%s\n",
                s.part.c_str(),
                s.search     ? "search"
                : s.occluded ? "occluded"
                             : "tracking",
                s.inliers,
                s.coverage,
                s.rmse_mm,
                s.error_mm,
                s.published ? " (published)" : "");
  }
  // The lowest threshold on a score at which at most 0.5 % of what it publishes (RMSE <= 4 mm as
  // well) is more than 5 mm off, and what share of the good estimates it keeps.
  int good_total = 0;
  for (const Sample& s : samples) good_total += s.found && !s.occluded && s.error_mm <= 5;
  const auto thresholds = [&](const char* what, const std::function<double(const Sample&)>& score) {
    std::printf("\n%s threshold   published   >5 mm off   share off   good estimates kept\n", what);
    double chosen = -1, kept = 0;
    for (int t = 0; t <= 19; ++t) {
      const double th = t * 0.05;
      int pub = 0, off = 0, good = 0;
      for (const Sample& s : samples) {
        if (!s.found || s.occluded || score(s) < th || s.rmse_mm > 4) continue;
        ++pub, off += s.error_mm > 5, good += s.error_mm <= 5;
      }
      const double share = pub ? 100.0 * off / pub : 0, keep = good_total ? 100.0 * good / good_total : 0.0;
      if (chosen < 0 && share <= 0.5) chosen = th, kept = keep;
      std::printf("  %.2f   %9d   %9d   %8.2f %%   %6.1f %%\n", th, pub, off, share, keep);
    }
    std::printf(
        "%s: the lowest threshold with at most 0.5 %% of published estimates more than 5 mm off is %.2f, "
        "keeping %.1f %% of the good ones\n",
        what,
        chosen,
        kept);
  };
  thresholds("inliers", [](const Sample& s) { return s.inliers; });
  thresholds("confidence (inliers x coverage)", [](const Sample& s) { return s.confidence; });
  // Tracking under a hand: does the confidence still predict the error, and what is published?
  int occluded = 0, occluded_published = 0, occluded_wrong = 0, occluded_good = 0;
  std::vector<double> occluded_err;
  for (const Sample& s : samples) {
    if (!s.occluded) continue;
    ++occluded;
    if (s.found && s.error_mm <= 5) ++occluded_good;
    if (s.published) ++occluded_published, occluded_wrong += s.error_mm > 5, occluded_err.push_back(s.error_mm);
  }
  std::printf(
      "\ntracking updates with a hand over the part: %d; published %d (%d more than 5 mm off), %d within 5 mm; "
      "median error of the published %.2f mm\n",
      occluded,
      occluded_published,
      occluded_wrong,
      occluded_good,
      Percentile(occluded_err, 0.5));
  curve(
      "occluded: inliers", [](const Sample& s) { return s.inliers; }, true);
  curve(
      "occluded: confidence", [](const Sample& s) { return s.confidence; }, true);
  std::printf(
      "(the tracker publishes a search at inliers >= %.2f and confidence >= %.2f, tracking at inliers >= %.2f; "
      "RMSE <= 4 mm)\n",
      TrackerOptions().align.min_inlier_fraction,
      TrackerOptions().search_min_confidence,
      TrackerOptions().track_min_inlier_fraction);
  return 0;
}
