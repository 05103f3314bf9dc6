#pragma once
// PCL's stock recognition pipeline, seed 003's, the peer of tests/recognition_bench (built into
// the benchmark only). Set up as its documentation and the seed describe it:
//   training  each part seen from 80 viewpoints round it (a sphere, as PCL's
//             render_views_tesselated_sphere makes views from a mesh: here the model's points a
//             z-buffer keeps), each view thinned at the recognizer's voxel, its normals, and its
//             VFH (pcl::VFHEstimation); each part's keypoints (one per 5 mm: ISS3D, the seed's,
//             gives too few on small parts) and SHOT352 descriptors on its whole surface, once;
//   per frame the same foreground and Euclidean clusters as ours (the bench's plane and the
//             background taken away, pcl::EuclideanClusterExtraction at the same tolerance);
//             each cluster's VFH, its nearest training view by the chi-square distance (PCL's VFH
//             tutorial) names the part, unless it is farther than the threshold (twice the 95th
//             percentile of the training views' leave-one-out distances: unknown);
//             the pose: the same keypoints and SHOT on the cluster, each matched to its nearest model
//             descriptor (every match: the correspondence-grouping tutorial's squared distance
//             under 0.25 left too few on this sensor's readings for RANSAC),
//             RANSAC on the matches (CorrespondenceRejectorSampleConsensus, 5 mm, 5000
//             iterations), then ICP (pcl::IterativeClosestPoint, 1 cm, 50 iterations).
// Scored by the benchmark exactly as ours is.

#include <memory>
#include <string>
#include <vector>

#include "sar/tracking/recognition.h"

namespace sar::bench {

/// What both peers start from: ours' foreground of `frame` (pooled from `pooled` frames) and its
/// Euclidean clusters at ours' tolerance; sets `out`'s counts and segmentation time.
struct PeerSegments {
  std::vector<Eigen::Vector3f> foreground;
  std::vector<std::vector<int>> clusters;
};
PeerSegments SegmentForPeer(const DepthFrame& frame,
                            int pooled,
                            const tracking::BenchRecognizer& ours,
                            tracking::BenchRecognition* out);

class PclRecognition {
 public:
  PclRecognition(const PinholeCamera& depth_intrinsics,
                 const Pose& workbench_from_depth,
                 const std::vector<tracking::KnownPart>& parts);
  ~PclRecognition();
  /// One frame: the foreground from `ours` (the same readings), then the stock pipeline.
  /// `frame` pooled from `pooled` frames, as for BenchRecognizer::Recognize.
  tracking::BenchRecognition Recognize(const DepthFrame& frame,
                                       int pooled,
                                       const tracking::BenchRecognizer& ours) const;
  std::string Describe() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar::bench
