#pragma once
// Small geometry the placement check and the bench recognizer share (private to the module).

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/registration/model.h"

namespace sar::tracking {

/// Per pixel of a depth sensor, row-major: the ray through it scaled to z = 1 (distortion
/// removed), NaN where there is none. A reading of d metres there is the point ray * d.
inline std::vector<Eigen::Vector3f> DepthRays(const PinholeCamera& k) {
  std::vector<Eigen::Vector3f> rays(static_cast<size_t>(k.width) * k.height, Eigen::Vector3f::Constant(NAN));
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      const auto r = k.Unproject({x, y});
      if (r && r->z() > 0) rays[static_cast<size_t>(y) * k.width + x] = (*r / r->z()).cast<float>();
    }
  }
  return rays;
}

/// The model's box at `pose`, in the pose's target frame.
inline Eigen::AlignedBox3d PosedBounds(const registration::Model& model, const Pose& pose) {
  const Eigen::AlignedBox3f b = model.bounds();
  Eigen::AlignedBox3d out;
  for (int i = 0; i < 8; ++i)
    out.extend(pose * b.corner(static_cast<Eigen::AlignedBox3f::CornerType>(i)).cast<double>());
  return out;
}

/// `target_from_model` turned by `deg` about the model's vertical (z) through the middle of its
/// box: where a lookalike turn of the part would stand.
inline Pose TurnedAboutMiddle(const Pose& target_from_model, const registration::Model& model, double deg) {
  const Eigen::Vector3d mid = model.bounds().center().cast<double>();
  const Pose to_mid(Eigen::Quaterniond::Identity(), mid), from_mid(Eigen::Quaterniond::Identity(), -mid);
  const Pose turn(Eigen::Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ())),
                  Eigen::Vector3d::Zero());
  return target_from_model * to_mid * turn * from_mid;
}

}  // namespace sar::tracking
