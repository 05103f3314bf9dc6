#include <algorithm>
#include <chrono>
#include <cstdio>

#include "sar/core/error.h"
#include "sar/core/options.h"
#include "sar/core/yaml.h"
#include "sar/tracking/tracking.h"

namespace sar::tracking {

using registration::AlignGlobal;
using registration::AlignOptions;
using registration::AlignReport;
using registration::Cloud;
using registration::IcpOptions;
using registration::ModelOptions;
using registration::PreprocessOptions;
using registration::RefineIcp;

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

const OptionTable<TrackerOptions>& TrackerOptions::Table() {
  using O = TrackerOptions;
  static const OptionTable<O> table =
      OptionTable<O>()
          .Section("model", &O::model, ModelOptions::Table())
          .Section("preprocess", &O::preprocess, PreprocessOptions::Table())
          .Section("align", &O::align, AlignOptions::Table())
          .Section("refine", &O::refine, IcpOptions::Table())
          .Section("track", &O::track, IcpOptions::Table())
          .Section("recover", &O::recover, IcpOptions::Table())
          .Add("track_min_inlier_fraction", &O::track_min_inlier_fraction, Range::AboveUpTo(0, 1))
          .Add("search_min_confidence", &O::search_min_confidence, Range::Between(0, 1))
          .Add("min_points", &O::min_points, Range::AtLeast(10))
          .Add("max_jump_m", &O::max_jump_m, Range::Above(0))
          .Add("max_jump_deg", &O::max_jump_deg, Range::Above(0))
          .Add("rests_on_support", &O::rests_on_support)
          .Add("support_z_m", &O::support_z_m)
          .Add("support_tolerance_m", &O::support_tolerance_m, Range::Above(0));
  return table;
}
bool TrackerOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void TrackerOptions::Check() const { Table().Check(*this); }

TrackerOptions LoadTrackerOptions(const YamlNode& n) { return TrackerOptions::Table().Load(n); }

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

PartTracker::PartTracker(std::shared_ptr<const registration::Model> model,
                         const PinholeCamera& k,
                         const Pose& workbench_from_depth,
                         TrackerOptions options)
    : model_(std::move(model)),
      options_((options.Check(), options)),
      pre_(k, workbench_from_depth, options_.preprocess),
      viewpoint_(workbench_from_depth.translation().cast<float>()) {
  SAR_CHECK(model_);
}

// Physical plausibility: a part on the bench has its lowest point on the bench. How far above
// (positive) or below the support the part's lowest model point lies at `workbench_from_part`.
double PartTracker::SupportOffset(const Pose& workbench_from_part) const {
  float lowest = 1e9f;
  const Eigen::Matrix3f r = workbench_from_part.RotationMatrix().cast<float>();
  const Eigen::Vector3f t = workbench_from_part.translation().cast<float>();
  for (const auto& p : model_->points()) lowest = std::min(lowest, (r * p + t).z());
  return lowest - options_.support_z_m;
}

PoseEstimate PartTracker::Update(const DepthFrame& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  PoseEstimate e;
  e.timestamp_s = frame.timestamp_s;
  Cloud scene = pre_.Run(frame);  // workbench frame
  auto support_offset = [&](const Pose& pose) { return SupportOffset(pose); };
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
    e.workbench_from_part = r.target_from_model;
    e.inlier_fraction = r.inlier_fraction;
    e.coverage = r.coverage;
    e.confidence = r.coverage >= 0 ? r.inlier_fraction * r.coverage : r.inlier_fraction;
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
      const double jump = (a.target_from_model * centre - last_.workbench_from_part * centre).norm();
      const double turn = Eigen::AngleAxisd(a.target_from_model.RotationMatrix().transpose() *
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
  registration::EstimateNormals(&scene, options_.preprocess.normal_radius_m, viewpoint_);
  std::function<bool(const Pose&)> admissible;
  if (options_.rests_on_support) {
    admissible = [&](const Pose& p) { return std::abs(support_offset(p)) <= options_.support_tolerance_m; };
  }
  const AlignReport r = AlignGlobal(*model_, scene, options_.align, options_.refine, admissible);
  if (r.success) {
    const double confidence = r.coverage >= 0 ? r.inlier_fraction * r.coverage : r.inlier_fraction;
    if (confidence >= options_.search_min_confidence) return take(r, TrackState::kSearching);
    // It explains the readings but leaves much of the part unseen: a twin (the gearbox's cover
    // matched turned, a leg of a thin part on another). Not published; searched again next frame.
    char buf[200];
    std::snprintf(buf,
                  sizeof buf,
                  "not sure: %.0f %% of the readings fit, covering %.0f %% of the part's visible surface "
                  "(confidence %.2f, need %.2f)",
                  100 * r.inlier_fraction,
                  100 * std::max(0.0, r.coverage),
                  confidence,
                  options_.search_min_confidence);
    e.state = TrackState::kSearching;
    e.inlier_fraction = r.inlier_fraction;
    e.coverage = r.coverage;
    e.confidence = confidence;
    e.reason = buf;
    return finish(e);
  }
  e.state = TrackState::kSearching;
  e.reason = "not found: " + r.reason;
  return finish(e);
}

}  // namespace sar::tracking
