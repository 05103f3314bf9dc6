#include <algorithm>
#include <chrono>
#include <cstdio>

#include "internal.h"
#include "sar/core/error.h"
#include "sar/core/yaml.h"

namespace sar::tracking {

TrackerOptions::TrackerOptions() {
  refine.max_distance_m = 0.01;  // after RANSAC the pose is close
  refine.max_iterations = 30;
  track.max_distance_m = 0.07;  // the seed's tracking ICP: 0.07 m, <= 300 iterations
  track.max_iterations = 300;
  track.converged_m = 1e-4;       // noise keeps finer updates going; the next frame goes on from here
  track.symmetric_points = 1000;  // frame to frame: a cheaper symmetric term (the next frame goes on)
  recover.symmetric_points = 1000;
  recover.max_distance_m = 0.2;  // the seed's recovery: point-to-plane, 0.2 m, <= 400 iterations
  recover.max_iterations = 400;  //   (correspondences reach as far as the model's grid: grid_margin_m)
}

void TrackerOptions::Check() const {
  model.Check();
  preprocess.Check();
  align.Check();
  refine.Check();
  track.Check();
  recover.Check();
  SAR_CHECK_MSG(track_min_inlier_fraction > 0 && track_min_inlier_fraction <= 1, "track_min_inlier_fraction");
  SAR_CHECK_MSG(min_points >= 10, "min_points " << min_points);
  SAR_CHECK_MSG(max_jump_m > 0 && max_jump_deg > 0 && support_tolerance_m > 0,
                "max_jump_m / max_jump_deg / support_tolerance_m");
}

namespace {
void LoadIcp(const YamlNode& n, IcpOptions* o) {
  n.CheckKeys({"point_to_plane",
               "max_distance_m",
               "max_iterations",
               "converged_m",
               "inlier_distance_m",
               "symmetric_weight",
               "symmetric_distance_m",
               "symmetric_points",
               "max_incidence_deg",
               "robust_scale_m"});
  o->symmetric_points = n.Get<int>("symmetric_points", o->symmetric_points);
  o->robust_scale_m = n.Get<double>("robust_scale_m", o->robust_scale_m);
  o->symmetric_weight = n.Get<double>("symmetric_weight", o->symmetric_weight);
  o->symmetric_distance_m = n.Get<double>("symmetric_distance_m", o->symmetric_distance_m);
  o->max_incidence_deg = n.Get<double>("max_incidence_deg", o->max_incidence_deg);
  o->point_to_plane = n.Get<bool>("point_to_plane", o->point_to_plane);
  o->max_distance_m = n.Get<double>("max_distance_m", o->max_distance_m);
  o->max_iterations = n.Get<int>("max_iterations", o->max_iterations);
  o->converged_m = n.Get<double>("converged_m", o->converged_m);
  o->inlier_distance_m = n.Get<double>("inlier_distance_m", o->inlier_distance_m);
}
}  // namespace

TrackerOptions LoadTrackerOptions(const YamlNode& n) {
  n.CheckKeys({"model",
               "preprocess",
               "align",
               "refine",
               "track",
               "recover",
               "track_min_inlier_fraction",
               "min_points",
               "max_jump_m",
               "max_jump_deg",
               "rests_on_support",
               "support_z_m",
               "support_tolerance_m"});
  TrackerOptions o;
  if (auto m = n.Find("model")) {
    m->CheckKeys({"points",
                  "keypoint_voxel_m",
                  "iss_keypoints",
                  "feature_radius_m",
                  "grid_voxel_m",
                  "grid_margin_m",
                  "visible_only"});
    o.model.iss_keypoints = m->Get<bool>("iss_keypoints", o.model.iss_keypoints);
    o.model.visible_only = m->Get<bool>("visible_only", o.model.visible_only);
    o.model.points = m->Get<int>("points", o.model.points);
    o.model.keypoint_voxel_m = m->Get<double>("keypoint_voxel_m", o.model.keypoint_voxel_m);
    o.model.feature_radius_m = m->Get<double>("feature_radius_m", o.model.feature_radius_m);
    o.model.grid_voxel_m = m->Get<double>("grid_voxel_m", o.model.grid_voxel_m);
    o.model.grid_margin_m = m->Get<double>("grid_margin_m", o.model.grid_margin_m);
  }
  if (auto p = n.Find("preprocess")) {
    p->CheckKeys({"region_min", "region_max", "target_points", "normal_radius_m", "edge_erosion_px", "edge_jump_mm"});
    o.preprocess.edge_erosion_px = p->Get<int>("edge_erosion_px", o.preprocess.edge_erosion_px);
    o.preprocess.edge_jump_mm = p->Get<int>("edge_jump_mm", o.preprocess.edge_jump_mm);
    if (p->Has("region_min")) o.preprocess.region.min() = (*p)["region_min"].AsVector3();
    if (p->Has("region_max")) o.preprocess.region.max() = (*p)["region_max"].AsVector3();
    o.preprocess.target_points = p->Get<int>("target_points", o.preprocess.target_points);
    o.preprocess.normal_radius_m = p->Get<double>("normal_radius_m", o.preprocess.normal_radius_m);
  }
  if (auto a = n.Find("align")) {
    a->CheckKeys({"max_iterations",
                  "correspondences_per_point",
                  "edge_similarity",
                  "inlier_distance_m",
                  "min_inlier_fraction",
                  "max_rmse_m",
                  "score_points",
                  "early_stop_fraction"});
    o.align.max_iterations = a->Get<int>("max_iterations", o.align.max_iterations);
    o.align.correspondences_per_point = a->Get<int>("correspondences_per_point", o.align.correspondences_per_point);
    o.align.edge_similarity = a->Get<double>("edge_similarity", o.align.edge_similarity);
    o.align.inlier_distance_m = a->Get<double>("inlier_distance_m", o.align.inlier_distance_m);
    o.align.min_inlier_fraction = a->Get<double>("min_inlier_fraction", o.align.min_inlier_fraction);
    o.align.max_rmse_m = a->Get<double>("max_rmse_m", o.align.max_rmse_m);
    o.align.score_points = a->Get<int>("score_points", o.align.score_points);
    o.align.early_stop_fraction = a->Get<double>("early_stop_fraction", o.align.early_stop_fraction);
  }
  if (auto r = n.Find("refine")) LoadIcp(*r, &o.refine);
  if (auto r = n.Find("track")) LoadIcp(*r, &o.track);
  if (auto r = n.Find("recover")) LoadIcp(*r, &o.recover);
  o.track_min_inlier_fraction = n.Get<double>("track_min_inlier_fraction", o.track_min_inlier_fraction);
  o.min_points = n.Get<int>("min_points", o.min_points);
  o.max_jump_m = n.Get<double>("max_jump_m", o.max_jump_m);
  o.max_jump_deg = n.Get<double>("max_jump_deg", o.max_jump_deg);
  o.rests_on_support = n.Get<bool>("rests_on_support", o.rests_on_support);
  o.support_z_m = n.Get<double>("support_z_m", o.support_z_m);
  o.support_tolerance_m = n.Get<double>("support_tolerance_m", o.support_tolerance_m);
  try {
    o.Check();
  } catch (const CheckError& e) {
    n.Fail(std::string("inconsistent tracker options: ") + e.what());
  }
  return o;
}

const char* ToString(TrackState s) {
  switch (s) {
    case TrackState::kSearching:
      return "searching";
    case TrackState::kTracking:
      return "tracking";
    case TrackState::kRecovering:
      return "recovering";
    case TrackState::kLost:
      return "lost";
  }
  return "?";
}

PartTracker::PartTracker(std::shared_ptr<const PartModel> model,
                         const PinholeCamera& k,
                         const Pose& workbench_from_depth,
                         TrackerOptions options)
    : model_(std::move(model)),
      options_((options.Check(), options)),
      pre_(k, workbench_from_depth, options_.preprocess),
      viewpoint_(workbench_from_depth.translation().cast<float>()) {
  SAR_CHECK(model_);
}

PoseEstimate PartTracker::Update(const DepthFrame& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  PoseEstimate e;
  e.timestamp_s = frame.timestamp_s;
  SceneCloud scene = pre_.Run(frame);
  // Physical plausibility: a part on the bench has its lowest point on the bench.
  auto support_offset = [&](const Pose& pose) {
    float lowest = 1e9f;
    const Eigen::Matrix3f r = pose.RotationMatrix().cast<float>();
    const Eigen::Vector3f t = pose.translation().cast<float>();
    for (const auto& p : model_->points()) lowest = std::min(lowest, (r * p + t).z());
    return lowest - options_.support_z_m;
  };
  auto supported = [&](PoseEstimate& est) {
    if (!est.valid || !options_.rests_on_support) return;
    const double off = support_offset(est.workbench_from_part);
    if (std::abs(off) > options_.support_tolerance_m) {
      est.valid = false;
      est.state = est.state == TrackState::kSearching ? TrackState::kSearching : TrackState::kLost;
      char buf[128];
      std::snprintf(buf,
                    sizeof buf,
                    "a fit %s the bench by %.0f mm (something else has the part's shape)",
                    off > 0 ? "floating above" : "sunk into",
                    1000 * std::abs(off));
      est.reason = buf;
    }
  };
  auto finish = [&](PoseEstimate est) {
    supported(est);
    est.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    last_ = est;
    return est;
  };
  if (static_cast<int>(scene.points.size()) < options_.min_points) {
    e.state = TrackState::kLost;
    e.reason = scene.valid_in_region == 0
                   ? "no depth readings in the region"
                   : "too few points in the region (" + std::to_string(scene.points.size()) + ")";
    return finish(e);
  }
  // Tracking from the last good pose; then a wider recovery.
  // A valid alignment becomes the published estimate.
  auto take = [&](const AlignReport& r, TrackState state) {
    e.state = state;
    e.valid = true;
    e.workbench_from_part = r.workbench_from_part;
    e.confidence = r.inlier_fraction;
    e.rmse_m = r.rmse_m;
    return finish(e);
  };
  if (last_.valid) {
    AlignOptions accept = options_.align;
    accept.min_inlier_fraction = options_.track_min_inlier_fraction;
    // A fit far from the last pose is not the part moving between two frames: it is ICP pulled
    // onto something else (a hand over the part). Rejected, never published.
    const Eigen::Vector3d centre = model_->bounds().center().cast<double>();
    auto plausible = [&](const AlignReport& a) {
      const double jump = (a.workbench_from_part * centre - last_.workbench_from_part * centre).norm();
      const double turn = Eigen::AngleAxisd(a.workbench_from_part.RotationMatrix().transpose() *
                                            last_.workbench_from_part.RotationMatrix())
                              .angle() *
                          180 / M_PI;
      return jump <= options_.max_jump_m && turn <= options_.max_jump_deg;
    };
    const AlignReport r = RefineIcp(*model_, scene, last_.workbench_from_part, options_.track, accept);
    if (r.success && plausible(r)) return take(r, TrackState::kTracking);
    AlignReport rr = RefineIcp(*model_, scene, last_.workbench_from_part, options_.recover, accept);
    if (rr.success && plausible(rr)) return take(rr, TrackState::kRecovering);
    // Lost: say so (no pose), and search again from the next frame on.
    e.state = TrackState::kLost;
    e.reason = "tracking lost: " +
               (rr.success ? std::string("the fit jumped further than a part moves in a frame") : rr.reason);
    return finish(e);
  }
  EstimateNormals(&scene, options_.preprocess.normal_radius_m, viewpoint_);
  std::function<bool(const Pose&)> admissible;
  if (options_.rests_on_support) {
    admissible = [&](const Pose& p) { return std::abs(support_offset(p)) <= options_.support_tolerance_m; };
  }
  const AlignReport r = AlignGlobal(*model_, scene, options_.align, options_.refine, admissible);
  if (r.success) return take(r, TrackState::kSearching);
  e.state = TrackState::kSearching;
  e.reason = "not found: " + r.reason;
  return finish(e);
}

}  // namespace sar::tracking
