#include "sar/core/pose.h"

#include <cmath>

#include "sar/core/error.h"

namespace sar {

Pose::Pose(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation)
    : rotation_(rotation.normalized()), translation_(translation) {}

Pose::Pose(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation)
    : rotation_(Eigen::Quaterniond(rotation).normalized()), translation_(translation) {}

Pose Pose::FromMatrix(const Eigen::Matrix4d& m) {
  SAR_CHECK_MSG((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() < 1e-9,
                "last row of a rigid transform must be 0 0 0 1");
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.topLeftCorner<3, 3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  SAR_CHECK_MSG(r.determinant() > 0, "rotation block is a reflection");
  return {r, m.topRightCorner<3, 1>()};
}

Pose Pose::FromEulerXyz(double rx, double ry, double rz, const Eigen::Vector3d& translation) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX());
  return {q, translation};
}

Eigen::Matrix4d Pose::Matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = RotationMatrix();
  m.topRightCorner<3, 1>() = translation_;
  return m;
}

Pose Pose::Inverse() const {
  const Eigen::Quaterniond inv = rotation_.conjugate();
  return {inv, -(inv * translation_)};
}

Pose Pose::operator*(const Pose& other) const {
  return {rotation_ * other.rotation_, rotation_ * other.translation_ + translation_};
}

double Pose::AngleRad() const {
  // 2 * atan2(|v|, |w|) is accurate near 0 and pi, unlike acos.
  return 2.0 * std::atan2(rotation_.vec().norm(), std::abs(rotation_.w()));
}

double RotationErrorRad(const Pose& a, const Pose& b) { return (a.Inverse() * b).AngleRad(); }

double TranslationError(const Pose& a, const Pose& b) { return (a.translation() - b.translation()).norm(); }

}  // namespace sar
