#pragma once
// A surface to register against (docs/tracking.md): points sampled from a mesh (area-weighted) or
// taken from a measured surface, normals, FPFH at keypoints, and a nearest-point grid around it
// (the O(1) correspondence search of every ICP and RANSAC scoring step). A model's points are in
// its own frame, "model"; a registration finds target_from_model. PCL types stay in the sources.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/core/pose.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::registration {

struct ModelOptions {
  int points = 3000;                ///< points sampled from the mesh surface
  double keypoint_voxel_m = 0.006;  ///< keypoints: one per voxel of this size
  bool iss_keypoints = true;        ///< ISS (PCL: salient radius 2.5 voxels, non-maxima 1 voxel); false: one per voxel
  double feature_radius_m = 0.025;  ///< FPFH support radius
  double grid_voxel_m = 0.002;      ///< nearest-point grid resolution
  double grid_margin_m = 0.06;      ///< the grid reaches this far beyond the model
  uint64_t seed = 1;
  /// Keep only surface a sensor above the part can see. false: the whole surface (a part that may
  /// lie any way up), its features each over the side of the surface its point faces (a sensor
  /// sees one face of a thin plate, not both).
  bool visible_only = true;
  /// Which way is up in the model's frame when the part stands where it will be tracked (the
  /// bench's normal, rotated into the model frame): "above" for visible_only. A mesh drawn y-up,
  /// or a shaft laid on its side, sees its other faces from above. Set from the part's expected
  /// pose by the code that knows it (not a file key); normalised.
  Eigen::Vector3d up_in_model = Eigen::Vector3d::UnitZ();
  /// up_in_model for a part that stands at `workbench_from_part` (the bench's +z in the part frame).
  static Eigen::Vector3d UpFrom(const Pose& workbench_from_part) {
    return workbench_from_part.RotationMatrix().transpose() * Eigen::Vector3d::UnitZ();
  }
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<ModelOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// A surface ready to be registered: sampled points, features, nearest-point grid.
class Model {
 public:
  /// Prepares the model of a mesh (scaled to metres by `scale`; the model frame is the mesh's).
  /// With `cache_dir`, the result is stored there and reused while the mesh's content and the
  /// options are the same. InputError when the mesh has no faces.
  static std::shared_ptr<const Model> Prepare(const Mesh& mesh,
                                              double scale,
                                              const ModelOptions& options,
                                              const std::string& cache_dir = "");
  /// The model of a measured surface (a scan so far, model frame, metres, with normals): no
  /// sampling; FPFH at keypoints only with `features` (for AlignGlobal; RefineIcp needs none).
  /// InputError with fewer than 50 points.
  static std::shared_ptr<const Model> FromPoints(std::vector<Eigen::Vector3f> points,
                                                 std::vector<Eigen::Vector3f> normals,
                                                 const ModelOptions& options,
                                                 bool features);
  ~Model();

  const std::vector<Eigen::Vector3f>& points() const;  ///< model frame, metres
  const std::vector<Eigen::Vector3f>& normals() const;
  size_t keypoint_count() const;
  Eigen::AlignedBox3f bounds() const;
  bool loaded_from_cache() const;
  /// Index of the model point nearest to p (model frame) or -1 outside the grid.
  int Nearest(const Eigen::Vector3f& p_in_model) const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  Model();
  static std::shared_ptr<Model> Empty(const ModelOptions& options);  ///< the options' radii set, nothing else
  std::unique_ptr<Impl> impl_;
};

/// One point per voxel of `voxel_m` (the one nearest the voxel's centre), as indices in order.
std::vector<int> VoxelSubsampleIndices(const std::vector<Eigen::Vector3f>& points, double voxel_m);

}  // namespace sar::registration
