#include "sar/core/pose.h"

#include <gtest/gtest.h>

#include <random>

#include "sar/core/error.h"

namespace sar {
namespace {

Pose RandomPose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  return {q.normalized(), Eigen::Vector3d(u(rng), u(rng), u(rng))};
}

TEST(Pose, ComposeAndInverseAgreeWithMatrices) {
  std::mt19937 rng(7);
  for (int i = 0; i < 100; ++i) {
    const Pose a_from_b = RandomPose(rng), b_from_c = RandomPose(rng);
    const Pose a_from_c = a_from_b * b_from_c;
    EXPECT_LT((a_from_c.Matrix() - a_from_b.Matrix() * b_from_c.Matrix()).norm(), 1e-12);
    EXPECT_LT((a_from_c.Inverse().Matrix() - a_from_c.Matrix().inverse()).norm(), 1e-12);
    const Eigen::Vector3d p_in_c(0.3, -0.2, 1.5);
    EXPECT_LT((a_from_c * p_in_c - a_from_b * (b_from_c * p_in_c)).norm(), 1e-12);
  }
}

TEST(Pose, FromMatrixRoundTripsAndRejectsNonRigid) {
  std::mt19937 rng(8);
  const Pose p = RandomPose(rng);
  EXPECT_LT((Pose::FromMatrix(p.Matrix()).Matrix() - p.Matrix()).norm(), 1e-12);
  Eigen::Matrix4d bad = p.Matrix();
  bad(3, 0) = 1;
  EXPECT_THROW(Pose::FromMatrix(bad), CheckError);
  Eigen::Matrix4d mirror = Eigen::Matrix4d::Identity();
  mirror(0, 0) = -1;
  EXPECT_THROW(Pose::FromMatrix(mirror), CheckError);
}

TEST(Pose, EulerAndAngle) {
  const Pose p = Pose::FromEulerXyz(0, 0, M_PI / 2, Eigen::Vector3d(1, 2, 3));
  EXPECT_LT((p * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 3, 3)).norm(), 1e-12);
  EXPECT_NEAR(p.AngleRad(), M_PI / 2, 1e-12);
  EXPECT_NEAR(RotationErrorRad(p, Pose::Identity()), M_PI / 2, 1e-12);
  EXPECT_NEAR(TranslationError(p, Pose::Identity()), std::sqrt(14.0), 1e-12);
}

}  // namespace
}  // namespace sar
