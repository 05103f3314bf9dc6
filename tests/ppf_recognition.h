#pragma once
// Point-pair features (Drost et al. 2010), the other candidate beside seed 003's
// pipeline, a peer of tests/recognition_bench (built into the benchmark only), as PCL implements
// them (pcl::PPFEstimation, pcl::PPFHashMapSearch, pcl::PPFRegistration) and set up as PCL's
// ppf_object_recognition app does, its steps scaled to these parts as Drost's are (to each
// part's diameter):
//   training  each part's whole surface with its normals (the runtime's model) thinned to one
//             point per voxel of 0.05 of its diameter (Drost's tau_d), every pair's feature in
//             PPFHashMapSearch (angles in steps of 12 degrees, distances in steps of the voxel);
//   per frame the same foreground and Euclidean clusters as ours; in each cluster, thinned at the
//             part's voxel with its normals estimated as ours are (towards the sensor), every
//             part no bigger than the cluster allows is registered (every 5th point a
//             reference, poses clustered within 0.1 of the diameter and 30 degrees), the pose
//             refined by ICP (pcl::IterativeClosestPoint, 1 cm, 50 iterations, as the PCL peer)
//             and scored by what it explains: the share of the cluster's readings within 5 mm
//             of the posed part (ours' explained_m) times the share of the posed part's points
//             facing the sensor (a z-buffer keeps those the part itself does not hide) within
//             5 mm of a reading. The best score names the part if it reaches the threshold; its
//             readings are taken away and what is left split again (Euclidean clusters) and
//             searched (two parts pressed together are one cluster), up to 4 parts a cluster.
// OpenCV contrib's cv::ppf_match_3d was tried first and left: training the six parts had not
// finished after 9 minutes (the housing, first, with 2463 sampled points, not after 2). Its
// training hash table walks a bucket's whole chain on every insert, and overwrites the entry of
// another key in the same bucket (docs/recognition.md).
// Scored by the benchmark exactly as ours is. PCL stays in the .cc.

#include <memory>
#include <string>
#include <vector>

#include "sar/tracking/recognition.h"

namespace sar::bench {

struct PpfSettings {
  double sampling = 0.05;      ///< the voxel and the distance step, of the part's diameter (Drost's tau_d)
  double angle_deg = 12;       ///< the angle step (PPFHashMapSearch's default)
  int scene_step = 5;          ///< every this many thinned scene points is a reference point
  double position = 0.1;       ///< poses within this share of the diameter ...
  double rotation_deg = 30;    ///< ... and this turn are one cluster of votes
  double explained_m = 0.005;  ///< as ours (RecognitionOptions::explained_m)
  /// Explained share x seen share naming a part: ours' min_confidence, a score of the same kind.
  /// On 5 scenes of seed 1 (not those reported) it took 4 tools and hands for parts of 12, where
  /// 0.3 took 17, and kept 23 of the 27 right names.
  double min_score = 0.55;
};

class PpfRecognition {
 public:
  PpfRecognition(const Pose& workbench_from_depth,
                 const std::vector<tracking::KnownPart>& parts,
                 const PpfSettings& settings);
  ~PpfRecognition();
  tracking::BenchRecognition Recognize(const DepthFrame& frame,
                                       int pooled,
                                       const tracking::BenchRecognizer& ours) const;
  std::string Describe() const;
  double train_s() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar::bench
