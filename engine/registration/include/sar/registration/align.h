#pragma once
// Registering a model to a cloud (docs/tracking.md): the seed's search (section VI of the
// projector paper: FPFH matches -> RANSAC with pre-rejection -> ICP), made faster and measured,
// and ICP from a prior. Both return target_from_model, where "target" is the cloud's frame, with
// a report that says how the solver ended and, when it rejects, why.

#include <functional>
#include <string>

#include "sar/core/pose.h"
#include "sar/registration/cloud.h"
#include "sar/registration/model.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::registration {

struct AlignOptions {
  int max_iterations = 20000;         ///< RANSAC hypotheses at most
  int correspondences_per_point = 5;  ///< nearest model features per scene keypoint
  double edge_similarity = 0.9;       ///< pre-rejection: sample edge lengths must agree this well
  double inlier_distance_m = 0.005;   ///< a cloud point within this of the model is an inlier
  double min_inlier_fraction = 0.5;   ///< of the cloud's points, to accept
  double max_rmse_m = 0.004;          ///< of the inliers, to accept
  int score_points = 400;             ///< cloud points used to score a hypothesis
  double early_stop_fraction = 0.85;  ///< stop when a hypothesis explains this much
  /// > 0: a cloud point at least this far in front of the model's surface along the sensor's ray
  /// through it (a hand over the part) counts neither for nor against the fit: it is left out of
  /// the inlier fraction's denominator. 0: every point counts. Needs the cloud's viewpoint.
  double occluder_gap_m = 0;
  /// > 0: only the cloud points within the posed model's bounding box grown by this count for or
  /// against the fit (the rest are other things on the bench); 0: all of them.
  double score_margin_m = 0;
  uint64_t seed = 1;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<AlignOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

struct IcpOptions {
  bool point_to_plane = true;
  double max_distance_m = 0.07;  ///< correspondences farther than this are dropped
  int max_iterations = 300;
  double converged_m = 1e-5;  ///< stop when an update moves points less than this
  double inlier_distance_m = 0.005;
  double robust_scale_m =
      0;  ///< Geman-McClure scale of point-to-plane residuals (0: least squares; 3 mm measured worse)
  /// Model-to-cloud term (point-to-point, from the model points the sensor can see to the
  /// nearest cloud point within `symmetric_distance_m`), weighted against the cloud-to-model
  /// term by this (0: off). Seen from above, a box's sides give no readings and its silhouette
  /// readings are missing, so the cloud-to-model term alone lets the model slide sideways
  /// within the top face; the model's boundary pulled into the cloud centres it.
  double symmetric_weight = 0.3;
  double symmetric_distance_m = 0.006;
  int symmetric_points = 0;       ///< model points in that term at most (0: all; a third measured
                                  ///<   0.55 instead of 0.34 mm median on the housing's search)
  double max_incidence_deg = 75;  ///< model points seen more obliquely than this are not "seen"
  /// The update turns only about the model's z axis and moves only along its x and y: the model
  /// stands on its z = 0 plane, and a pose that has the target's support there keeps it there
  /// (a scan: the part on the bench, the tilt and height set by the bench plane the view sees).
  /// Point-to-plane only.
  bool planar = false;
  /// Directions the pairs constrain weakly (a surface of revolution turning about its axis, a
  /// plane sliding along itself) do not move: an eigenvalue of the step's system under this
  /// times the largest (rotations scaled by the model's half size) keeps the start's value along
  /// its direction (0: off). Point-to-plane only.
  double min_eigen_ratio = 0;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<IcpOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// How a registration ended.
enum class AlignOutcome {
  kAccepted,       ///< the fit passed the acceptance thresholds
  kNoPoints,       ///< the cloud has no points (or too few, or no normals, for a search)
  kNoMatches,      ///< no feature matches, or no consistent triple of them
  kTooFewInliers,  ///< the best fit explains too little of the cloud
  kRmseTooHigh,    ///< the best fit's inliers lie too far from the model
  kInadmissible,   ///< every fit broke the caller's rule (`admissible`)
};
const char* ToString(AlignOutcome outcome);

/// How the last ICP run stopped.
enum class IcpStop {
  kNotRun,
  kConverged,              ///< an update moved points less than `converged_m`
  kIterationLimit,         ///< `max_iterations` reached
  kTooFewCorrespondences,  ///< fewer than 6 pairs within `max_distance_m`
};
const char* ToString(IcpStop stop);

struct AlignReport {
  bool success = false;  ///< outcome == kAccepted
  AlignOutcome outcome = AlignOutcome::kNoPoints;
  IcpStop icp_stop = IcpStop::kNotRun;
  Pose target_from_model;
  double inlier_fraction = 0;    ///< of the cloud's points (less the occluders, with occluder_gap_m)
  double rmse_m = 0;             ///< of the inliers
  double occluder_fraction = 0;  ///< of the cloud's points: in front of the model (AlignOptions::occluder_gap_m)
  double outside_fraction = 0;   ///< of the cloud's points: beyond AlignOptions::score_margin_m
  int scored_points = 0;         ///< the cloud points the inlier fraction is of
  /// Of the model's points facing the sensor (within IcpOptions::max_incidence_deg), the
  /// fraction with a cloud point within the inlier distance; -1 without the cloud's viewpoint.
  /// A fit that explains the cloud but leaves part of the model unseen is suspect.
  double coverage = -1;
  int iterations = 0;  ///< RANSAC hypotheses (search) or ICP iterations (refinement)
  double seconds = 0;
  std::string reason;  ///< why it was rejected, in words
};

/// Finds the model in the cloud without a prior (FPFH + RANSAC + ICP). Needs the cloud's normals.
/// `admissible` (optional) vetoes physically impossible poses before one is chosen.
AlignReport AlignGlobal(const Model& model,
                        const Cloud& cloud,
                        const AlignOptions& align,
                        const IcpOptions& refine,
                        const std::function<bool(const Pose&)>& admissible = {});
/// ICP from an initial target_from_model, accepted by `accept`'s thresholds.
AlignReport RefineIcp(const Model& model,
                      const Cloud& cloud,
                      const Pose& initial_target_from_model,
                      const IcpOptions& icp,
                      const AlignOptions& accept);

}  // namespace sar::registration
