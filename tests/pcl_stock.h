#pragma once
// PCL's pipelines, the peers of tests/tracking_bench (docs/tracking.md): built into the
// benchmark only, never into the shipped libraries. Set up as PCL's documentation and a
// competent user would: what is the model's is prepared once, outside the timed calls, as ours.

#include <memory>
#include <string>

#include "sar/registration/align.h"

namespace sar::bench {

/// The settings of PCL's prerejective search (alignment_prerejective.cpp's names).
struct PclSearchSettings {
  double leaf_m = 0.005;                 ///< VoxelGrid leaf, model and scene
  double normal_radius_m = 0.01;         ///< the scene's normals, after downsampling
  double feature_radius_m = 0.025;       ///< FPFH
  int iterations = 50000;                ///< setMaximumIterations
  int randomness = 5;                    ///< setCorrespondenceRandomness
  float similarity = 0.9f;               ///< setSimilarityThreshold
  double max_correspondence_m = 0.0125;  ///< setMaxCorrespondenceDistance (the tutorial: 2.5 leaves)
  float inlier_fraction = 0.25f;         ///< setInlierFraction
  std::string Describe() const;
};
/// The tutorial's own settings, with its 5 mm leaf (our inlier distance and keypoint spacing).
PclSearchSettings PclTutorialSettings();
/// Settings scaled to a part: what `tracking_bench tune` varies, from the tutorial's (scaled).
struct PclTuning {
  double leaf_m = 0.005;
  double normal_leaves = 2;       ///< the normals' radius, in leaves
  double feature_fraction = 0.1;  ///< FPFH radius, as a fraction of the part's bounding-box diagonal
  int iterations = 50000;
  int randomness = 5;
  float similarity = 0.9f;
  double correspondence_leaves = 2.5;
  float inlier_fraction = 0.25f;
  PclSearchSettings For(double part_diagonal_m) const;
};

/// The model as PCL's pipelines use it: voxel-downsampled (VoxelGrid), FPFH of every point, and
/// a point-to-plane ICP with the model as its target (its k-d tree built once).
struct PclModel;
std::shared_ptr<PclModel> PreparePclModel(const registration::Model& model, const PclSearchSettings& settings);
size_t SiftKeypointCount(const PclModel& pcl_model);  ///< the model's, for the seed's pipeline

/// The PCL alignment tutorial (alignment_prerejective.cpp) with the model's settings: the scene
/// voxel-downsampled at the same leaf, normals and FPFH of every point (timed),
/// SampleConsensusPrerejective, then ICP. Scored with our measure and acceptance rule.
registration::AlignReport AlignPclSearch(PclModel& pcl_model,
                                         const registration::Model& model,
                                         const registration::Cloud& scene,
                                         const registration::AlignOptions& accept);

/// The seed's pipeline (the projector paper, section VI): SIFT keypoints (on curvature) and FPFH
/// there, SAC-IA (pcl::SampleConsensusInitialAlignment), then point-to-plane ICP.
registration::AlignReport AlignSeedPipeline(PclModel& pcl_model,
                                            const registration::Model& model,
                                            const registration::Cloud& scene,
                                            const registration::AlignOptions& accept);

/// pcl::IterativeClosestPointWithNormals (point to plane) from an initial pose, at our stopping
/// rule: the same correspondence distance and iteration limit, and it stops when an update moves
/// the model less than `icp.converged_m` (translation, and rotation at the model's size).
registration::AlignReport RefinePclIcp(PclModel& pcl_model,
                                       const registration::Model& model,
                                       const registration::Cloud& scene,
                                       const Pose& initial,
                                       const registration::IcpOptions& icp,
                                       const registration::AlignOptions& accept);

}  // namespace sar::bench
