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
  // Frame to frame: correspondences within 1 cm (a part moved faster than 30 cm/s is caught by
  // the recovery), converged to 10 um, the whole symmetric term. The seed's 7 cm, 0.1 mm and a
  // third of the symmetric term left each frame's fit where the last one was: the smoothed pose
  // of the gearbox at rest on the structured-light twin was 0.76 mm / 0.53 deg off; 0.32 / 0.31.
  track.max_distance_m = 0.01;
  track.max_iterations = 300;
  track.converged_m = 1e-5;
  track.symmetric_points = 1000;
  recover.symmetric_points = 1000;
  recover.max_distance_m = 0.2;  // the seed's recovery: point-to-plane, 0.2 m, <= 400 iterations
  recover.max_iterations = 400;  //   (correspondences reach as far as the model's grid: grid_margin_m)
}

const OptionTable<SmoothingOptions>& SmoothingOptions::Table() {
  using O = SmoothingOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("min_cutoff_hz", &O::min_cutoff_hz, Range::AtLeast(0))
                                          .Add("beta_s_per_m", &O::beta_s_per_m, Range::AtLeast(0))
                                          .Add("beta_rot_s_per_rad", &O::beta_rot_s_per_rad, Range::AtLeast(0))
                                          .Add("derivative_cutoff_hz", &O::derivative_cutoff_hz, Range::Above(0))
                                          .Add("reset_m", &O::reset_m, Range::Above(0))
                                          .Add("reset_deg", &O::reset_deg, Range::Above(0));
  return table;
}

PoseSmoother::PoseSmoother(SmoothingOptions options, const Eigen::Vector3d& centre) : o_(options), centre_(centre) {}

namespace {
// The One Euro filter's smoothing factor for a cut-off and a time step.
double Alpha(double cutoff_hz, double dt) {
  const double tau = 1.0 / (2 * M_PI * cutoff_hz);
  return 1.0 / (1.0 + tau / dt);
}
}  // namespace

Pose PoseSmoother::Add(const Pose& workbench_from_part, double t_s) {
  const Eigen::Vector3d p = workbench_from_part * centre_;
  const Eigen::Quaterniond q = workbench_from_part.rotation().normalized();
  const double dt = t_s - t_;
  const double moved = (p - p_).norm(), turned = q.angularDistance(q_);
  if (o_.min_cutoff_hz <= 0 || !started_ || !(dt > 0) || moved > o_.reset_m || turned > o_.reset_deg * M_PI / 180) {
    started_ = true;
    t_ = t_s;
    p_ = p, q_ = q;
    velocity_ = angular_velocity_ = Eigen::Vector3d::Zero();
    return workbench_from_part;
  }
  t_ = t_s;
  // The speeds are low-passed as vectors (each frame's noise points another way and averages
  // out; its magnitude would not).
  const double ad = Alpha(o_.derivative_cutoff_hz, dt);
  const Eigen::AngleAxisd turn(q * q_.inverse());
  velocity_ += ad * ((p - p_) / dt - velocity_);
  angular_velocity_ += ad * (turn.axis() * turn.angle() / dt - angular_velocity_);
  p_ += Alpha(o_.min_cutoff_hz + o_.beta_s_per_m * velocity_.norm(), dt) * (p - p_);
  q_ = q_.slerp(Alpha(o_.min_cutoff_hz + o_.beta_rot_s_per_rad * angular_velocity_.norm(), dt), q).normalized();
  const Eigen::Vector3d t = p_ - q_.toRotationMatrix() * centre_;
  return Pose(q_, t);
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
          .Add("track_occluder_gap_m", &O::track_occluder_gap_m, Range::AtLeast(0))
          .Add("track_score_margin_m", &O::track_score_margin_m, Range::AtLeast(0))
          .Add("search_min_confidence", &O::search_min_confidence, Range::Between(0, 1))
          .Add("search_sure_confidence", &O::search_sure_confidence, Range::Between(0, 1))
          .Add("min_points", &O::min_points, Range::AtLeast(10))
          .Add("max_jump_m", &O::max_jump_m, Range::Above(0))
          .Add("max_jump_deg", &O::max_jump_deg, Range::Above(0))
          .Section("smoothing", &O::smoothing, SmoothingOptions::Table())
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

namespace {

// How sure a fit is (PoseEstimate::confidence): the inlier fraction x the coverage, or the inlier
// fraction alone where there is no coverage.
double Confidence(const AlignReport& r) { return r.coverage >= 0 ? r.inlier_fraction * r.coverage : r.inlier_fraction; }

}  // namespace

PartTracker::PartTracker(std::shared_ptr<const registration::Model> model,
                         const PinholeCamera& k,
                         const Pose& workbench_from_depth,
                         TrackerOptions options)
    : model_(std::move(model)),
      options_((options.Check(), options)),
      pre_(k, workbench_from_depth, options_.preprocess),
      viewpoint_(workbench_from_depth.translation().cast<float>()),
      smoother_(options_.smoothing,
                model_ ? Eigen::Vector3d(model_->bounds().center().cast<double>()) : Eigen::Vector3d::Zero()) {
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
    // A track update is smoothed; a search's or a recovery's pose starts the smoothing again.
    if (state != TrackState::kTracking) smoother_.Reset();
    e.workbench_from_part = smoother_.Add(r.target_from_model, frame.timestamp_s);
    e.inlier_fraction = r.inlier_fraction;
    e.occluder_fraction = r.occluder_fraction;
    e.coverage = r.coverage;
    e.confidence = Confidence(r);
    e.rmse_m = r.rmse_m;
    return finish(e);
  };
  if (last_.valid) {
    AlignOptions accept = options_.align;
    accept.min_inlier_fraction = options_.track_min_inlier_fraction;
    accept.occluder_gap_m = options_.track_occluder_gap_m;
    accept.score_margin_m = options_.track_score_margin_m;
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
    // The fraction is of the readings near the part, not in front of it: a handful of stray
    // readings where a part was lifted away would explain themselves. (ICP needs 6.)
    constexpr int kMinScoredPoints = 20;
    auto enough = [&](const AlignReport& a) { return a.scored_points >= kMinScoredPoints; };
    const AlignReport r = RefineIcp(*model_, scene, last_.workbench_from_part, options_.track, accept);
    if (r.success && enough(r) && plausible(r)) return take(r, TrackState::kTracking);
    AlignReport rr = RefineIcp(*model_, scene, last_.workbench_from_part, options_.recover, accept);
    if (rr.success && enough(rr) && plausible(rr)) return take(rr, TrackState::kRecovering);
    // Lost: say so (no pose), and search again from the next frame on.
    e.state = TrackState::kLost;
    e.reason =
        "tracking lost: " + (!rr.success   ? rr.reason
                             : !enough(rr) ? "too few readings near the part (" + std::to_string(rr.scored_points) + ")"
                                           : std::string("the fit jumped further than a part moves in a frame"));
    return finish(e);
  }
  registration::EstimateNormals(&scene, options_.preprocess.normal_radius_m, viewpoint_);
  std::function<bool(const Pose&)> admissible;
  if (options_.rests_on_support) {
    admissible = [&](const Pose& p) { return std::abs(support_offset(p)) <= options_.support_tolerance_m; };
  }
  auto confidence_of = [](const AlignReport& a) { return a.success ? Confidence(a) : -1.0; };
  AlignReport r = AlignGlobal(*model_, scene, options_.align, options_.refine, admissible);
  if (r.success && confidence_of(r) < options_.search_sure_confidence) {
    // Unsure: a second opinion from another random sequence; the more confident wins.
    AlignOptions again = options_.align;
    again.seed = options_.align.seed * 0x9E3779B97F4A7C15ull + 1;
    AlignReport second = AlignGlobal(*model_, scene, again, options_.refine, admissible);
    if (confidence_of(second) > confidence_of(r)) r = std::move(second);
  }
  if (r.success) {
    const double confidence = confidence_of(r);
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
