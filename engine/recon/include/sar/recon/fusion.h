#pragma once
// Fusing depth frames of a part into one surface (docs/scanning.md): a voxel-hashed truncated
// signed distance field on the CPU (KinectFusion's running average; blocks of 8^3 voxels exist
// only near the surface seen), each frame cropped to the scan region first, and its zero level
// extracted by marching tetrahedra (cubes split into six tetrahedra along one diagonal: a crack-
// free surface with shared vertices, no case tables). OpenCV stays in the sources.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/sensing/frames.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::recon {

struct FusionOptions {
  double voxel_m = 0.0015;      ///< TSDF voxel
  double truncation_m = 0.006;  ///< TSDF truncation distance
  int max_weight = 64;          ///< running average over at most this many frames
  double max_depth_m = 1.5;     ///< farther readings are ignored
  /// The scan region in the object frame (the turntable's or the part's): readings outside are
  /// not the part. Its bottom sits above the support so the bench is cut away.
  Eigen::AlignedBox3d region{Eigen::Vector3d(-0.15, -0.15, 0.004), Eigen::Vector3d(0.15, 0.15, 0.3)};
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<FusionOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

struct SurfacePoints {
  std::vector<Eigen::Vector3f> points, normals;  ///< object frame, metres
};

class TsdfFusion {
 public:
  TsdfFusion(const PinholeCamera& depth_intrinsics, FusionOptions options);
  ~TsdfFusion();
  /// Crops the frame to the scan region and fuses it seen from `object_from_depth`. Returns the
  /// readings kept.
  int Integrate(const DepthFrame& frame, const Pose& object_from_depth);
  /// The zero level of the fused field as a triangle mesh (object frame; vertex normals point out
  /// of the part). Open where the surface was not seen.
  MeshPrimitive ExtractMesh() const;
  /// The mesh's vertices with their normals, one point per voxel: oriented points for Poisson.
  SurfacePoints Surface() const;
  /// The same from a mesh ExtractMesh gave.
  SurfacePoints SurfaceOf(const MeshPrimitive& mesh) const;
  int frames() const { return frames_; }
  size_t blocks() const;                                 ///< allocated 8^3-voxel blocks
  double integrate_seconds() const { return seconds_; }  ///< summed over the frames

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int frames_ = 0;
  double seconds_ = 0;
};

}  // namespace sar::recon
