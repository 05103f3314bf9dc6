#include "sar/camera/gl_projection.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <random>

namespace sar {
namespace {

// Randomised intrinsics: skew, fx != fy, principal point off-centre and often outside the image.
PinholeCamera RandomIntrinsics(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  PinholeCamera c;
  c.width = 640 + static_cast<int>(1400 * u(rng));
  c.height = 480 + static_cast<int>(800 * u(rng));
  c.fx = 600 + 2000 * u(rng);
  c.fy = c.fx * (0.9 + 0.2 * u(rng));
  c.skew = 30 * (u(rng) - 0.5);
  c.cx = c.width * (-0.2 + 1.4 * u(rng));
  c.cy = c.height * (0.7 + 0.6 * u(rng));  // near the bottom edge or below it
  return c;
}

Pose RandomPose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  return {Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized(), Eigen::Vector3d(u(rng), u(rng), u(rng))};
}

TEST(GlProjection, MatchesProjectPointsWithinMicroPixels) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const PinholeCamera c = RandomIntrinsics(rng);
    const Pose camera_from_world = RandomPose(rng);
    const Eigen::Matrix4d pv = GlProjectionMatrix(c) * GlViewMatrix(camera_from_world);
    std::vector<cv::Point3d> world;
    while (world.size() < 40) {
      const Eigen::Vector3d p_cam(u(rng), u(rng), 0.3 + 2.0 * (u(rng) + 1));
      const Eigen::Vector3d p_world = camera_from_world.Inverse() * p_cam;
      world.emplace_back(p_world.x(), p_world.y(), p_world.z());
    }
    cv::Mat rvec, tvec, rmat;
    cv::eigen2cv(camera_from_world.RotationMatrix(), rmat);
    cv::Rodrigues(rmat, rvec);
    cv::eigen2cv(camera_from_world.translation(), tvec);
    const cv::Matx33d k(c.fx, c.skew, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    std::vector<cv::Point2d> expected;
    cv::projectPoints(world, rvec, tvec, k, cv::noArray(), expected);
    for (size_t i = 0; i < world.size(); ++i) {
      const Eigen::Vector4d clip = pv * Eigen::Vector4d(world[i].x, world[i].y, world[i].z, 1);
      const Eigen::Vector2d px = PixelFromClip(clip, c.width, c.height);
      // OpenCV drops K(0,1); add the skew term back (docs in pinhole.h).
      const double u_cv = expected[i].x + c.skew * (expected[i].y - c.cy) / c.fy;
      worst = std::max({worst, std::abs(px.x() - u_cv), std::abs(px.y() - expected[i].y)});
      // Depth inside the clip range maps inside [-1, 1].
      EXPECT_LE(std::abs(clip.z() / clip.w()), 1.0);
    }
  }
  EXPECT_LT(worst, 1e-6) << "worst disagreement " << worst << " px";
  std::cout << "[ figures  ] GL projection vs cv::projectPoints: worst " << worst << " px over 8000 points\n";
}

TEST(GlProjection, NearAndFarPlanesMapToMinusOneAndOne) {
  PinholeCamera c;
  c.width = 800, c.height = 600, c.fx = c.fy = 700, c.cx = 400, c.cy = 580;
  const ClipRange clip{0.25, 3.0};
  const Eigen::Matrix4d p = GlProjectionMatrix(c, clip);
  const Eigen::Vector4d at_near = p * Eigen::Vector4d(0, 0, -0.25, 1);
  const Eigen::Vector4d at_far = p * Eigen::Vector4d(0.1, 0.2, -3.0, 1);
  EXPECT_NEAR(at_near.z() / at_near.w(), -1.0, 1e-12);
  EXPECT_NEAR(at_far.z() / at_far.w(), 1.0, 1e-12);
}

TEST(GlProjection, LookAtPutsTargetOnPrincipalPointAndUpAtTop) {
  PinholeCamera c;
  c.width = 1280, c.height = 800, c.fx = c.fy = 1500, c.cx = 640, c.cy = 790;
  const Eigen::Vector3d eye(0, -0.3, 1.0), target(0, 0.1, 0);
  const Pose camera_from_world = LookAt(eye, target, Eigen::Vector3d::UnitY()).Inverse();
  const Eigen::Vector2d px = c.Project(camera_from_world * target);
  EXPECT_NEAR(px.x(), c.cx, 1e-9);
  EXPECT_NEAR(px.y(), c.cy, 1e-9);
  // A point further along +y (the up hint) appears higher in the image (smaller v).
  EXPECT_LT(c.Project(camera_from_world * Eigen::Vector3d(0, 0.2, 0)).y(), px.y());
  // +x of the bench appears to the right.
  EXPECT_GT(c.Project(camera_from_world * Eigen::Vector3d(0.1, 0.1, 0)).x(), px.x());
}

TEST(DistortionRemap, MapsEveryOutputPixelToItsRayOnTheCanvas) {
  PinholeCamera c;
  c.width = 320, c.height = 200, c.fx = 400, c.fy = 410, c.skew = 2, c.cx = 150, c.cy = 190;
  c.distortion = {-0.25, 0.08, 0.001, -0.002, 0.0};
  const DistortionRemap remap = BuildDistortionRemap(c, 2.0);
  ASSERT_EQ(remap.map.size(), static_cast<size_t>(2 * c.width * c.height));
  EXPECT_TRUE(remap.canvas.distortion.IsZero());
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> uu(0, c.width - 1), vv(0, c.height - 1);
  for (int i = 0; i < 200; ++i) {
    const int u = uu(rng), v = vv(rng);
    const size_t idx = 2 * (static_cast<size_t>(v) * c.width + u);
    const Eigen::Vector2d canvas_px(remap.map[idx], remap.map[idx + 1]);
    ASSERT_TRUE(remap.canvas.InImage(canvas_px));
    // The canvas pixel and the output pixel see the same ray.
    const auto ray = remap.canvas.Unproject(canvas_px);
    ASSERT_TRUE(ray);
    const Eigen::Vector2d back = c.Project(*ray);
    EXPECT_NEAR(back.x(), u, 1e-3);
    EXPECT_NEAR(back.y(), v, 1e-3);
  }
}

}  // namespace
}  // namespace sar
