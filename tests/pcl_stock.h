#pragma once
// PCL's pipelines, the peers of tests/tracking_bench (docs/tracking.md): built into the
// benchmark only, never into the shipped libraries. Set up as PCL's documentation and a
// competent user would: what is the model's is prepared once, outside the timed calls, as ours.

#include <memory>

#include "sar/registration/align.h"

namespace sar::bench {

/// The model as PCL's pipelines use it: voxel-downsampled (the tutorial's VoxelGrid), FPFH of
/// every point, and a point-to-plane ICP with the model as its target (its k-d tree built once).
struct PclModel;
std::shared_ptr<PclModel> PreparePclModel(const registration::Model& model, double leaf_m);
size_t SiftKeypointCount(const PclModel& pcl_model);  ///< the model's, for the seed's pipeline

/// The PCL alignment tutorial (alignment_prerejective.cpp): the scene voxel-downsampled at the
/// same leaf, normals and FPFH of every point (timed), SampleConsensusPrerejective with the
/// tutorial's settings, then ICP. Scored with our measure and acceptance rule.
registration::AlignReport AlignPclStock(PclModel& pcl_model,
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
