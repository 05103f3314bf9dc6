#pragma once
// Shared between the tracking sources: the model's data, FPFH with PCL, small geometry helpers.
#include <array>
#include <random>
#include <vector>

#include "sar/tracking/tracking.h"

namespace sar::tracking {

using Feature = std::array<float, 33>;

struct PartModel::Impl {
  std::vector<Eigen::Vector3f> points, normals;
  std::vector<int> keypoints;     ///< indices into points
  std::vector<Feature> features;  ///< one per keypoint
  // Nearest-point grid: origin (min corner), voxel, dims; -1 = no point within reach.
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  float voxel = 0.002f;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  std::vector<int> grid;
  Eigen::AlignedBox3f bounds;
  bool from_cache = false;
  double keypoint_voxel = 0.006, feature_radius = 0.025;  ///< the scene's features use the same
  bool iss = false;                                       ///<   keypoints and radii

  int Nearest(const Eigen::Vector3f& p) const {
    const Eigen::Vector3f g = (p - origin) / voxel;
    const int x = static_cast<int>(g.x()), y = static_cast<int>(g.y()), z = static_cast<int>(g.z());
    if (g.x() < 0 || g.y() < 0 || g.z() < 0 || x >= dims.x() || y >= dims.y() || z >= dims.z()) return -1;
    return grid[(static_cast<size_t>(z) * dims.y() + y) * dims.x() + x];
  }
};

/// FPFH (PCL) at `at` (indices into points), computed over all points with their normals.
std::vector<Feature> ComputeFpfh(const std::vector<Eigen::Vector3f>& points,
                                 const std::vector<Eigen::Vector3f>& normals,
                                 const std::vector<int>& at,
                                 double radius);
/// One index per occupied voxel (the point nearest the voxel's centre).
std::vector<int> VoxelSubsample(const std::vector<Eigen::Vector3f>& points, double voxel);
/// Keypoints of a cloud: one per voxel, or ISS (intrinsic shape signatures, PCL).
std::vector<int> Keypoints(const std::vector<Eigen::Vector3f>& points, double voxel, bool iss);
/// Rigid transform (least squares, Umeyama without scale) mapping src onto dst.
Eigen::Isometry3d Rigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst);

inline Pose ToPose(const Eigen::Isometry3d& t) { return Pose::FromMatrix(t.matrix()); }
inline Eigen::Isometry3d ToIso(const Pose& p) { return Eigen::Isometry3d(p.Matrix()); }

}  // namespace sar::tracking
