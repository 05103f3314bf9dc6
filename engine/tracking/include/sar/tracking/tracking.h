#pragma once
// 6-DoF pose of parts from the depth sensor (docs/tracking.md), on the registration module:
//   model:    a registration::Model of the part's mesh, cached on disk keyed by its content
//   sensor:   depth -> workbench frame, crop to a box above the bench, downsample, normals
//   search:   registration::AlignGlobal, accepted by inlier fraction and RMSE, or rejected
//             with the reason; a pose that floats above the bench or sinks into it is vetoed
//   tracking: ICP from the last pose; when it fails, a wider ICP (recovery); then search again
// States searching, tracking, recovering, lost, published with a confidence and the frame's
// time. PCL types stay in the registration module's sources.

#include <memory>
#include <string>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/registration/align.h"
#include "sar/registration/cloud.h"
#include "sar/registration/model.h"
#include "sar/sensing/frames.h"

namespace sar {
class YamlNode;
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::tracking {

/// Smoothing of a tracked part's pose over frames: the One Euro filter (Casiez, Roussel and
/// Vogel, CHI 2012), on the part's centre and on its rotation, with a reset. A part at rest is
/// averaged over many frames (each frame's noise is new: the structured-light twin's single
/// frame tilts a part by 0.4-0.5 deg); a moving one follows with little lag, because the
/// cut-off rises with the speed; a fit farther than the reset from the smoothed pose (the part
/// picked up, a search) replaces it at once, so the smoothing never lags by more than that.
struct SmoothingOptions {
  double min_cutoff_hz = 1.0;         ///< cut-off at rest (0: no smoothing)
  double beta_s_per_m = 100;          ///< the centre's cut-off rises by this x its speed (m/s)
  double beta_rot_s_per_rad = 20;     ///< the rotation's, by this x its angular speed (rad/s)
  double derivative_cutoff_hz = 1.0;  ///< the speeds' own low-pass
  double reset_m = 0.003;             ///< a fit this far from the smoothed centre replaces it
  double reset_deg = 2.0;             ///<   or turned this much from it
  static const OptionTable<SmoothingOptions>& Table();
};

/// One part's pose smoother (SmoothingOptions). Poses come with their frame's time.
class PoseSmoother {
 public:
  /// `centre`: the point of the part whose speed counts (its model's centre, model frame).
  PoseSmoother(SmoothingOptions options, const Eigen::Vector3d& centre);
  /// The smoothed pose after the raw fit `workbench_from_part` at time `t_s`.
  Pose Add(const Pose& workbench_from_part, double t_s);
  void Reset() { started_ = false; }

 private:
  SmoothingOptions o_;
  Eigen::Vector3d centre_;
  bool started_ = false;
  double t_ = 0;
  Eigen::Vector3d p_ = Eigen::Vector3d::Zero();                 ///< smoothed centre, workbench frame
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();       ///< smoothed rotation
  Eigen::Vector3d velocity_ = Eigen::Vector3d::Zero();          ///< the centre's, low-passed, m/s
  Eigen::Vector3d angular_velocity_ = Eigen::Vector3d::Zero();  ///< low-passed, rad/s
};

struct TrackerOptions {
  registration::ModelOptions model;
  registration::PreprocessOptions preprocess;
  registration::AlignOptions align;
  registration::IcpOptions refine;         ///< after RANSAC (its symmetric term: in the final polish only)
  registration::IcpOptions track;          ///< frame to frame
  registration::IcpOptions recover;        ///< when tracking fails: wider
  double track_min_inlier_fraction = 0.4;  ///< tracking continues above this (occlusion allowed)
  /// A tracking update leaves out of its inlier fraction the readings at least this far in front
  /// of the part (a hand over it: AlignOptions::occluder_gap_m; 0: they count against it).
  double track_occluder_gap_m = 0.01;
  /// A tracking update counts only the readings within the part's bounding box grown by this
  /// (AlignOptions::score_margin_m; 0: the whole region): an arm beside the part, another part on
  /// the bench, say nothing about its pose.
  double track_score_margin_m = 0.02;
  /// A search's pose is published when its confidence (inliers x coverage) reaches this: the
  /// lowest threshold at which tracking_reliability's six parts publish at most 0.5 % of poses
  /// more than 5 mm off (docs/tracking.md, "Confidence").
  double search_min_confidence = 0.55;
  /// A search whose confidence is below this is run again with another random sequence, and the
  /// more confident of the two kept (0: never). A twin (the gearbox's cover matched turned,
  /// confidence 0.57) comes from one unlucky RANSAC draw; the part's true pose, found by the second,
  /// scores higher (0.60-0.79 on the gearbox). Costs a second search on the unsure frames only.
  double search_sure_confidence = 0.7;
  int min_points = 150;               ///< fewer scene points in the region: nothing to find
  double max_jump_m = 0.02;           ///< tracking/recovery may move the part this far per frame
  double max_jump_deg = 15;           ///<   and turn it this much; more is a wrong fit (a hand), not motion
  SmoothingOptions smoothing;         ///< of the tracked pose over frames (a search's pose is not smoothed)
  bool rests_on_support = true;       ///< the part lies on the bench (or a fixture): a pose floating
  double support_z_m = 0.0;           ///<   above that height or sunk into it is a wrong fit (a hand
  double support_tolerance_m = 0.01;  ///<   over the part looks like its top face)
  TrackerOptions();
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<TrackerOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// Reads tracker options from YAML (keys: model, preprocess, align, refine, track, recover, ...).
TrackerOptions LoadTrackerOptions(const YamlNode& node);

enum class TrackState { kSearching, kTracking, kRecovering, kLost };
const char* ToString(TrackState s);

struct PoseEstimate {
  TrackState state = TrackState::kSearching;
  bool valid = false;  ///< a pose to use (tracking, or a successful search/recovery)
  Pose workbench_from_part;
  /// How sure: inlier_fraction x coverage (the inlier fraction alone when there is no coverage).
  /// Predicts the error (docs/tracking.md, "Confidence"); the inlier fraction alone does not.
  double confidence = 0;
  /// Of the scene points in the region (less those in front of the part, while tracking), the
  /// fraction the model explains.
  double inlier_fraction = 0;
  double occluder_fraction = 0;  ///< of the scene points: in front of the part (a hand), left out
  double coverage = -1;          ///< of the model's surface facing the sensor, the fraction the readings cover
  double rmse_m = 0;
  double timestamp_s = 0;  ///< of the frame it comes from
  double seconds = 0;      ///< time this update took
  std::string reason;      ///< why not valid
};

/// One part's tracker: call Update once per depth frame.
class PartTracker {
 public:
  PartTracker(std::shared_ptr<const registration::Model> model,
              const PinholeCamera& depth_intrinsics,
              const Pose& workbench_from_depth,
              TrackerOptions options);
  PoseEstimate Update(const DepthFrame& frame);
  const PoseEstimate& last() const { return last_; }

 private:
  double SupportOffset(const Pose& workbench_from_part) const;

  std::shared_ptr<const registration::Model> model_;
  TrackerOptions options_;
  registration::Preprocessor pre_;
  Eigen::Vector3f viewpoint_;
  PoseSmoother smoother_;
  PoseEstimate last_;
};

}  // namespace sar::tracking
