#pragma once
// Fusing depth frames of a part into one surface (docs/scanning.md): a voxel-hashed TSDF on the
// CPU (OpenCV contrib's kinfu HashTSDF volume), each frame segmented first (the bench and what
// lies outside the scan region are removed). OpenCV stays in the sources.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/sensing/frames.h"

namespace sar::recon {

struct FusionOptions {
  double voxel_m = 0.0015;       ///< TSDF voxel
  double truncation_m = 0.006;   ///< TSDF truncation distance
  int max_weight = 64;           ///< running average over at most this many frames
  double max_depth_m = 1.5;      ///< farther readings are ignored
  /// The scan region in the object frame (the turntable's or the part's): readings outside are
  /// not the part. Its bottom sits above the support so the bench is cut away.
  Eigen::AlignedBox3d region{Eigen::Vector3d(-0.15, -0.15, 0.004), Eigen::Vector3d(0.15, 0.15, 0.3)};
  void Check() const;
};

struct SurfacePoints {
  std::vector<Eigen::Vector3f> points, normals;  ///< object frame, metres
};

class TsdfFusion {
 public:
  TsdfFusion(const PinholeCamera& depth_intrinsics, FusionOptions options);
  ~TsdfFusion();
  /// Segments the frame (region) and fuses it seen from `object_from_depth`. Returns the
  /// readings kept.
  int Integrate(const DepthFrame& frame, const Pose& object_from_depth);
  /// The fused surface's points with normals (object frame): raycast from the fused frames' poses,
  /// one per voxel.
  SurfacePoints Surface() const;
  /// The fused surface as seen from a sensor pose (points and normals in the sensor's frame).
  SurfacePoints Raycast(const Pose& object_from_depth) const;
  /// The same with the sensor's image scaled by `scale` (0.5: half the rays each way).
  SurfacePoints RaycastScaled(const Pose& object_from_depth, double scale) const;
  int frames() const { return frames_; }
  double integrate_seconds() const { return seconds_; }  ///< summed over the frames

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int frames_ = 0;
  double seconds_ = 0;
};

}  // namespace sar::recon
