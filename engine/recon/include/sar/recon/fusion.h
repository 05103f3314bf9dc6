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
  double truncation_m = 0.006;  ///< TSDF truncation distance in front of a reading
  /// and behind it: a reading says little of what lies behind it. Behind a plate seen edge on,
  /// the whole truncation would reach out of its far face into space no view saw.
  double behind_m = 0.003;
  int max_weight = 64;       ///< running average over at most this many frames
  double max_depth_m = 1.5;  ///< farther readings are ignored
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

/// One view of the scene as the sensor read it (every reading, not the part's alone): each reading
/// says the space between the sensor and it is empty.
struct DepthView {
  Pose object_from_depth;
  const std::vector<uint16_t>* depth_mm = nullptr;  ///< the sensor's frame, row-major, 0: no reading
};

/// Free space (docs/scanning.md, "Meshing that respects free space"): a voxel the field never saw
/// is empty when the sensor saw past it, else solid (inside the part, or where no view reached).
struct CarveOptions {
  double margin_m = 0.003;  ///< a voxel this far in front of a reading along its ray is seen empty
  /// The same for a voxel no view's field reached (FusionOptions::behind_m behind every reading,
  /// or where none was): no surface was read within it, so the margin is for the reading's noise
  /// alone, not a surface's. Within the field a thin wall seen from one side, a flange seen edge
  /// on, keeps the wider margin.
  double unseen_margin_m = 0.0015;
  int min_views = 1;       ///< by this many views (a reading is the nearest of its 3 x 3 pixels)
  double support_z_m = 0;  ///< the support plane (object frame): below it is outside; the part stands on it
  /// Benches the part stood on in other passes (object frame; n . x + d: the height above one).
  /// What no view saw more than 2 mm under one of them is outside, not solid: no view of either
  /// pass reached the space under both benches, and the part was not there.
  std::vector<Eigen::Vector4d> benches;
  static const OptionTable<CarveOptions>& Table();
};

/// The closed surface between what is known empty and what is not: the fused field's zero level
/// where it was seen, the boundary of the space no view saw into elsewhere (a guess), and the base
/// on the support where the part stands on it. Watertight by construction.
struct CarvedMesh {
  MeshPrimitive mesh;         ///< object frame, normals out of the part
  std::vector<uint8_t> seen;  ///< per vertex: 1 on the surface the sensor saw, 0 guessed (unseen, or the base)
  size_t empty_voxels = 0;    ///< never in the field's band, and seen empty
  size_t unseen_voxels = 0;   ///< never in the field's band, and not seen empty: solid
  double seconds = 0;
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
  /// The closed mesh of the field with the free space `views` saw (CarveOptions). The field is
  /// taken down to the support as it is at the region's bottom, where the bench was cut away;
  /// where that section is empty, a column whose readings from the views above the support have
  /// their median more than 1.5 mm up is solid to that height (a floor thinner than the cut) and
  /// flagged seen there.
  CarvedMesh ExtractCarvedMesh(const std::vector<DepthView>& views, const CarveOptions& options) const;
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
