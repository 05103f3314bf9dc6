#pragma once
// A sensor's points of one frame, in a frame the code that makes it states: the preprocessor
// puts them in its target frame (the workbench, for tracking); the scanner keeps them in the
// depth sensor's frame. Variables name the frame (`scene_in_workbench`, `view_in_depth`).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <string>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/sensing/frames.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::registration {

/// Points (and normals) of one depth frame in one frame: the target frame of whoever made it.
struct Cloud {
  double timestamp_s = 0;
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;                        ///< empty until EstimateNormals
  int valid_in_region = 0;                                     ///< points in the region before downsampling
  Eigen::Vector3f viewpoint = Eigen::Vector3f::Constant(NAN);  ///< the sensor's origin, in the cloud's frame
};

struct PreprocessOptions {
  Eigen::AlignedBox3d region{Eigen::Vector3d(-0.3, -0.05, 0.008),
                             Eigen::Vector3d(0.3, 0.45, 0.4)};  ///< target frame (the workbench)
  int target_points = 2500;                                     ///< downsampled to about this many
  int edge_erosion_px = 0;  ///< drop readings this close (pixels) to a depth jump or a hole (0: keep; 2 measured worse)
  int edge_jump_mm = 15;    ///< a jump: neighbours differ by more than this
  int flying_pixel_neighbours = 0;  ///< drop readings with fewer neighbours near their depth (IsFlyingPixel; 0: keep)
  double flying_pixel_m = 0.01;     ///< near: within this at 1 m, scaled by z^2
  double normal_radius_m = 0.01;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<PreprocessOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// Precomputed rays of a depth sensor; turns frames into clouds in the target frame, cropped to
/// the region and downsampled.
class Preprocessor {
 public:
  Preprocessor(const PinholeCamera& depth_intrinsics, const Pose& target_from_depth, PreprocessOptions options);
  Cloud Run(const DepthFrame& frame) const;  ///< target frame
  const PreprocessOptions& options() const { return options_; }

 private:
  PinholeCamera k_;
  Pose target_from_depth_;
  PreprocessOptions options_;
  std::vector<Eigen::Vector3f> rays_;
};

/// Normals of a cloud, oriented towards `viewpoint` (the sensor, in the cloud's frame).
void EstimateNormals(Cloud* cloud, double radius_m, const Eigen::Vector3f& viewpoint);

/// The points split into objects: two points belong to one when a chain of points, each within
/// `tolerance_m` of the next, joins them (PCL's EuclideanClusterExtraction). Clusters of fewer
/// than `min_points` are dropped; indices into `points`, the largest cluster first.
std::vector<std::vector<int>> EuclideanClusters(const std::vector<Eigen::Vector3f>& points,
                                                double tolerance_m,
                                                int min_points);

}  // namespace sar::registration
