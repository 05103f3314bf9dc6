#pragma once
// Shared between the tracking sources: the model's data, FPFH with PCL, small geometry helpers.
#include <array>
#include <random>
#include <vector>

#include "sar/registration/align.h"
#include "sar/registration/cloud.h"
#include "sar/registration/model.h"

namespace sar::registration {

using Feature = std::array<float, 33>;

struct Model::Impl {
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
/// The same, each keypoint's over the surface that faces its side only (normals within 120
/// degrees of the nearest of 26 directions to its own): as a sensor sees a whole-surface model's
/// thin plate, one face and not both (the other face, 4 mm behind, lies well inside the support
/// radius).
std::vector<Feature> ComputeFpfhOneSided(const std::vector<Eigen::Vector3f>& points,
                                         const std::vector<Eigen::Vector3f>& normals,
                                         const std::vector<int>& at,
                                         double radius);
/// One index per occupied voxel (the point nearest the voxel's centre).
std::vector<int> VoxelSubsample(const std::vector<Eigen::Vector3f>& points, double voxel);
/// Keypoints of a cloud: one per voxel, or ISS (intrinsic shape signatures, PCL).
std::vector<int> Keypoints(const std::vector<Eigen::Vector3f>& points, double voxel, bool iss);
/// Rigid transform (least squares, Umeyama without scale) mapping src onto dst.
Eigen::Isometry3d Rigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst);

// The two ICP terms. The update is q' = exp([w]x) q + t for delta = (w, t), applied to scene
// points q already in the part frame; Jacobians are taken at delta = 0 (tracking_test checks them
// against central differences).
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// Point to plane: r = n . (q - p) for the scene point q and its model point p with normal n;
/// dr/d(delta) = [q x n; n].
Vector6d PointToPlaneJacobian(const Eigen::Vector3d& q, const Eigen::Vector3d& n);

/// The symmetric term's normal equations in closed form: for pairs (q, e = q - p) with
/// J = [-[q]x, I], H = sum J'J and g = sum J'e from sums of q, q q', |q|^2, q x e and e.
class SymmetricSums {
 public:
  void Add(const Eigen::Vector3d& q, const Eigen::Vector3d& e);
  int pairs() const { return pairs_; }
  Matrix6d H() const;
  Vector6d g() const;

 private:
  Eigen::Matrix3d qqt_ = Eigen::Matrix3d::Zero();
  Eigen::Vector3d sum_q_ = Eigen::Vector3d::Zero(), sum_qxe_ = Eigen::Vector3d::Zero(),
                  sum_e_ = Eigen::Vector3d::Zero();
  double sum_q2_ = 0;
  int pairs_ = 0;
};

inline Pose ToPose(const Eigen::Isometry3d& t) { return Pose::FromMatrix(t.matrix()); }
inline Eigen::Isometry3d ToIso(const Pose& p) { return Eigen::Isometry3d(p.Matrix()); }

}  // namespace sar::registration
