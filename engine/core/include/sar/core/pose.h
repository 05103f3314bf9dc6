#pragma once
// The one rigid-transform type of the project.
//
// Naming: a Pose is named `target_from_source`; it maps a point expressed in `source` into
// `target`: p_in_target = target_from_source * p_in_source. Composition reads right to left:
// a_from_c = a_from_b * b_from_c. Units: metres.
//
// Frames: workbench (world; z up, origin on the table), camera, projector, sensor, object.
// Camera-like frames (camera, projector, sensor) follow OpenCV: x right, y down, z forward.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sar {

class Pose {
 public:
  Pose() = default;
  Pose(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation);
  Pose(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation);

  static Pose Identity() { return {}; }
  /// From a 4x4 rigid matrix; the rotation block is re-orthonormalised. Checks the last row.
  static Pose FromMatrix(const Eigen::Matrix4d& m);
  /// Rotation about fixed axes x, then y, then z (R = Rz * Ry * Rx), angles in radians.
  static Pose FromEulerXyz(double rx, double ry, double rz, const Eigen::Vector3d& translation);

  const Eigen::Quaterniond& rotation() const { return rotation_; }
  const Eigen::Vector3d& translation() const { return translation_; }
  Eigen::Matrix3d RotationMatrix() const { return rotation_.toRotationMatrix(); }
  Eigen::Matrix4d Matrix() const;

  Pose Inverse() const;
  Pose operator*(const Pose& other) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation_ * p + translation_; }

  /// Rotation angle of this pose, radians in [0, pi].
  double AngleRad() const;

 private:
  Eigen::Quaterniond rotation_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
};

/// Angle between two rotations, radians, and distance between translations, metres.
double RotationErrorRad(const Pose& a, const Pose& b);
double TranslationError(const Pose& a, const Pose& b);

}  // namespace sar
