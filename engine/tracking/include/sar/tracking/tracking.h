#pragma once
// 6-DoF pose of parts from the depth sensor (docs/tracking.md). The pipeline of the seed
// (section VI of the projector paper), made faster and measured:
//   model:    points sampled from the mesh (area-weighted), normals, FPFH at keypoints, and a
//             nearest-point grid around the part (the O(1) correspondence search of every ICP
//             and RANSAC scoring step), cached on disk keyed by the mesh's content
//   sensor:   depth -> workbench frame, crop to a box above the bench, downsample, normals
//   search:   FPFH matches -> RANSAC with pre-rejection (edge-length ratios) -> ICP refinement;
//             accepted by inlier fraction and RMSE, or rejected with the reason
//   tracking: ICP from the last pose; when it fails, a wider ICP (recovery); then search again
// States searching, tracking, recovering, lost, published with a confidence and the frame's
// time. PCL types stay in the sources.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/sensing/frames.h"

namespace sar {
class YamlNode;
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::tracking {

struct ModelOptions {
  int points = 3000;                ///< points sampled from the mesh surface
  double keypoint_voxel_m = 0.006;  ///< keypoints: one per voxel of this size
  bool iss_keypoints = true;        ///< ISS (PCL: salient radius 2.5 voxels, non-maxima 1 voxel); false: one per voxel
  double feature_radius_m = 0.025;  ///< FPFH support radius
  double grid_voxel_m = 0.002;      ///< nearest-point grid resolution
  double grid_margin_m = 0.06;      ///< the grid reaches this far beyond the part
  uint64_t seed = 1;
  bool visible_only = true;  ///< keep only surface a sensor above the bench can see
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<ModelOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// A part ready to be found: sampled surface, features, nearest-point grid.
class PartModel {
 public:
  /// Prepares the model of a mesh (scaled to metres by `scale`). With `cache_dir`, the result is
  /// stored there and reused while the mesh's content and the options are the same.
  /// InputError when the mesh has no faces.
  static std::shared_ptr<const PartModel> Prepare(const Mesh& mesh,
                                                  double scale,
                                                  const ModelOptions& options,
                                                  const std::string& cache_dir = "");
  /// The model of a measured surface (a scan so far, part frame, metres, with normals): no
  /// sampling; FPFH at keypoints only with `features` (for AlignGlobal; RefineIcp needs none).
  /// InputError with fewer than 50 points.
  static std::shared_ptr<const PartModel> FromPoints(std::vector<Eigen::Vector3f> points,
                                                     std::vector<Eigen::Vector3f> normals,
                                                     const ModelOptions& options,
                                                     bool features);
  ~PartModel();

  const std::vector<Eigen::Vector3f>& points() const;  ///< part frame, metres
  const std::vector<Eigen::Vector3f>& normals() const;
  size_t keypoint_count() const;
  Eigen::AlignedBox3f bounds() const;
  bool loaded_from_cache() const;
  /// Index of the model point nearest to p (part frame) or -1 outside the grid.
  int Nearest(const Eigen::Vector3f& p_in_part) const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  PartModel();
  static std::shared_ptr<PartModel> Empty(const ModelOptions& options);  ///< the options' radii set, nothing else
  std::unique_ptr<Impl> impl_;
};

struct PreprocessOptions {
  Eigen::AlignedBox3d region{Eigen::Vector3d(-0.3, -0.05, 0.008),
                             Eigen::Vector3d(0.3, 0.45, 0.4)};  ///< workbench frame
  int target_points = 2500;                                     ///< downsampled to about this many
  int edge_erosion_px = 0;  ///< drop readings this close (pixels) to a depth jump or a hole (0: keep; 2 measured worse)
  int edge_jump_mm = 15;    ///< a jump: neighbours differ by more than this
  double normal_radius_m = 0.01;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<PreprocessOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// The sensor's points of one frame in the workbench frame, cropped and downsampled.
struct SceneCloud {
  double timestamp_s = 0;
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;                        ///< empty until EstimateNormals
  int valid_in_region = 0;                                     ///< points in the region before downsampling
  Eigen::Vector3f viewpoint = Eigen::Vector3f::Constant(NAN);  ///< the sensor's origin (workbench frame)
};

/// Precomputed rays of a depth sensor; turns frames into scene clouds.
class Preprocessor {
 public:
  Preprocessor(const PinholeCamera& depth_intrinsics, const Pose& workbench_from_depth, PreprocessOptions options);
  SceneCloud Run(const DepthFrame& frame) const;
  const PreprocessOptions& options() const { return options_; }

 private:
  PinholeCamera k_;
  Pose workbench_from_depth_;
  PreprocessOptions options_;
  std::vector<Eigen::Vector3f> rays_;
};

/// One point per voxel of `voxel_m` (the one nearest the voxel's centre), as indices in order.
std::vector<int> VoxelSubsampleIndices(const std::vector<Eigen::Vector3f>& points, double voxel_m);

/// Normals of a scene cloud, oriented towards `viewpoint` (the sensor, workbench frame).
void EstimateNormals(SceneCloud* cloud, double radius_m, const Eigen::Vector3f& viewpoint);

struct AlignOptions {
  int max_iterations = 20000;         ///< RANSAC hypotheses at most
  int correspondences_per_point = 5;  ///< nearest model features per scene keypoint
  double edge_similarity = 0.9;       ///< pre-rejection: sample edge lengths must agree this well
  double inlier_distance_m = 0.005;   ///< a scene point within this of the model is an inlier
  double min_inlier_fraction = 0.5;   ///< of the scene points in the region, to accept
  double max_rmse_m = 0.004;          ///< of the inliers, to accept
  int score_points = 400;             ///< scene points used to score a hypothesis
  double early_stop_fraction = 0.85;  ///< stop when a hypothesis explains this much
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
  /// Model-to-scene term (point-to-point, from the model points the sensor can see to the
  /// nearest scene point within `symmetric_distance_m`), weighted against the scene-to-model
  /// term by this (0: off). Seen from above, a box's sides give no readings and its silhouette
  /// readings are missing, so the scene-to-model term alone lets the model slide sideways
  /// within the top face; the model's boundary pulled into the scene centres it.
  double symmetric_weight = 0.3;
  double symmetric_distance_m = 0.006;
  int symmetric_points = 0;       ///< model points in that term at most (0: all; a third measured
                                  ///<   0.55 instead of 0.34 mm median on the housing's search)
  double max_incidence_deg = 75;  ///< model points seen more obliquely than this are not "seen"
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<IcpOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

struct AlignReport {
  bool success = false;
  Pose workbench_from_part;
  double inlier_fraction = 0;  ///< of the scene points
  double rmse_m = 0;           ///< of the inliers
  int iterations = 0;
  double seconds = 0;
  std::string reason;  ///< why it was rejected
};

/// Finds the part in the scene without a prior (FPFH + RANSAC + ICP). Needs scene normals.
/// `admissible` (optional) vetoes physically impossible poses before one is chosen.
AlignReport AlignGlobal(const PartModel& model,
                        const SceneCloud& scene,
                        const AlignOptions& align,
                        const IcpOptions& refine,
                        const std::function<bool(const Pose&)>& admissible = {});
/// ICP from an initial pose.
AlignReport RefineIcp(const PartModel& model,
                      const SceneCloud& scene,
                      const Pose& initial,
                      const IcpOptions& icp,
                      const AlignOptions& accept);

struct TrackerOptions {
  ModelOptions model;
  PreprocessOptions preprocess;
  AlignOptions align;
  IcpOptions refine;                       ///< after RANSAC (its symmetric term: in the final polish only)
  IcpOptions track;                        ///< frame to frame
  IcpOptions recover;                      ///< when tracking fails: wider
  double track_min_inlier_fraction = 0.4;  ///< tracking continues above this (occlusion allowed)
  int min_points = 150;                    ///< fewer scene points in the region: nothing to find
  double max_jump_m = 0.02;                ///< tracking/recovery may move the part this far per frame
  double max_jump_deg = 15;                ///<   and turn it this much; more is a wrong fit (a hand), not motion
  bool rests_on_support = true;            ///< the part lies on the bench (or a fixture): a pose floating
  double support_z_m = 0.0;                ///<   above that height or sunk into it is a wrong fit (a hand
  double support_tolerance_m = 0.01;       ///<   over the part looks like its top face)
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
  double confidence = 0;  ///< inlier fraction of the last alignment
  double rmse_m = 0;
  double timestamp_s = 0;  ///< of the frame it comes from
  double seconds = 0;      ///< time this update took
  std::string reason;      ///< why not valid
};

/// One part's tracker: call Update once per depth frame.
class PartTracker {
 public:
  PartTracker(std::shared_ptr<const PartModel> model,
              const PinholeCamera& depth_intrinsics,
              const Pose& workbench_from_depth,
              TrackerOptions options);
  PoseEstimate Update(const DepthFrame& frame);
  const PoseEstimate& last() const { return last_; }

 private:
  std::shared_ptr<const PartModel> model_;
  TrackerOptions options_;
  Preprocessor pre_;
  Eigen::Vector3f viewpoint_;
  PoseEstimate last_;
};

}  // namespace sar::tracking
