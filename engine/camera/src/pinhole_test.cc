#include "sar/camera/pinhole.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

namespace sar {
namespace {

PinholeCamera RandomCamera(std::mt19937& rng, bool with_skew) {
  std::uniform_real_distribution<double> u(0, 1);
  PinholeCamera c;
  c.width = 1280;
  c.height = 800;
  c.fx = 900 + 900 * u(rng);
  c.fy = c.fx * (0.95 + 0.1 * u(rng));
  c.skew = with_skew ? 20 * (u(rng) - 0.5) : 0;
  c.cx = 500 + 300 * u(rng);
  c.cy = 600 + 400 * u(rng);  // near or below the bottom edge, as projectors have it
  c.distortion = {0.2 * (u(rng) - 0.5),
                  0.1 * (u(rng) - 0.5),
                  0.004 * (u(rng) - 0.5),
                  0.004 * (u(rng) - 0.5),
                  0.02 * (u(rng) - 0.5)};
  return c;
}

cv::Matx33d CvK(const PinholeCamera& c) { return {c.fx, c.skew, c.cx, 0, c.fy, c.cy, 0, 0, 1}; }
cv::Vec<double, 5> CvD(const PinholeCamera& c) {
  const Distortion& d = c.distortion;
  return {d.k1, d.k2, d.p1, d.p2, d.k3};
}

TEST(Pinhole, ProjectAgreesWithOpenCv) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  for (int trial = 0; trial < 20; ++trial) {
    const PinholeCamera c = RandomCamera(rng, false);
    std::vector<cv::Point3d> pts;
    for (int i = 0; i < 50; ++i) pts.emplace_back(u(rng), u(rng), 1.0 + u(rng));
    std::vector<cv::Point2d> expected;
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(c), CvD(c), expected);
    for (size_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector2d px = c.Project({pts[i].x, pts[i].y, pts[i].z});
      EXPECT_NEAR(px.x(), expected[i].x, 1e-9);
      EXPECT_NEAR(px.y(), expected[i].y, 1e-9);
    }
  }
}

TEST(Pinhole, SkewIsTheKTermOpenCvLeavesOut) {
  // cv::projectPoints ignores K(0,1); with it added back (u += s * y''), the two agree.
  std::mt19937 rng(2);
  const PinholeCamera c = RandomCamera(rng, true);
  ASSERT_NE(c.skew, 0);
  std::vector<cv::Point3d> pts{{0.1, -0.2, 1.1}, {-0.3, 0.25, 0.9}};
  std::vector<cv::Point2d> cv_px;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(c), CvD(c), cv_px);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d px = c.Project({pts[i].x, pts[i].y, pts[i].z});
    const double y_distorted = (cv_px[i].y - c.cy) / c.fy;
    EXPECT_NEAR(px.x(), cv_px[i].x + c.skew * y_distorted, 1e-9);
    EXPECT_NEAR(px.y(), cv_px[i].y, 1e-9);
  }
}

TEST(Pinhole, UndistortInvertsDistortAndAgreesWithOpenCv) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 10; ++trial) {
    const PinholeCamera c = RandomCamera(rng, false);
    // Pixels of real rays (a random distortion need not be invertible over the whole image:
    // where it is not, Unproject rightly returns nothing).
    std::vector<cv::Point2d> pixels;
    for (int i = 0; i < 100; ++i) {
      const Eigen::Vector2d px = c.Project({1.2 * (u(rng) - 0.5), 1.2 * (u(rng) - 0.5), 1.0});
      pixels.emplace_back(px.x(), px.y());
    }
    std::vector<cv::Point2d> cv_norm;
    cv::undistortPoints(pixels,
                        cv_norm,
                        CvK(c),
                        CvD(c),
                        cv::noArray(),
                        cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-15));
    for (size_t i = 0; i < pixels.size(); ++i) {
      const auto ray = c.Unproject({pixels[i].x, pixels[i].y});
      ASSERT_TRUE(ray);
      // Round trip back to the pixel.
      const Eigen::Vector2d back = c.Project(*ray);
      EXPECT_NEAR(back.x(), pixels[i].x, 1e-8);
      EXPECT_NEAR(back.y(), pixels[i].y, 1e-8);
      EXPECT_NEAR(ray->x(), cv_norm[i].x, 1e-7);
      EXPECT_NEAR(ray->y(), cv_norm[i].y, 1e-7);
    }
  }
}

TEST(Pinhole, UnprojectRefusesPixelsTheDistortionCannotReach) {
  PinholeCamera c;
  c.width = c.height = 1, c.fx = c.fy = 1;
  c.distortion = {-0.0125876, -0.0481252, 0, 0, -0.00812897};  // distorted radius peaks at ~1.04
  EXPECT_FALSE(c.Unproject({0.76225, -0.729686}));             // radius 1.055: no ray
  EXPECT_TRUE(c.Unproject({0.5, -0.5}));
}

TEST(Pinhole, ScaledKeepsPixelCentres) {
  PinholeCamera c;
  c.width = 640, c.height = 480, c.fx = 500, c.fy = 510, c.cx = 320, c.cy = 240;
  const PinholeCamera half = c.Scaled(0.5);
  const Eigen::Vector3d p(0.1, 0.05, 1.0);
  const Eigen::Vector2d a = c.Project(p), b = half.Project(p);
  EXPECT_NEAR(b.x() + 0.5, (a.x() + 0.5) * 0.5, 1e-12);
  EXPECT_NEAR(b.y() + 0.5, (a.y() + 0.5) * 0.5, 1e-12);
}

TEST(Pinhole, ProblemNamesBadIntrinsics) {
  PinholeCamera c;
  EXPECT_FALSE(c.Problem().empty());
  c.width = 10, c.height = 10, c.fx = 10, c.fy = 10;
  EXPECT_TRUE(c.Problem().empty());
  c.cx = std::nan("");
  EXPECT_FALSE(c.Problem().empty());
}

TEST(Pinhole, PixelRaysProjectBackOntoTheirPixels) {
  PinholeCamera c;
  c.width = 64, c.height = 48, c.fx = 60, c.fy = 58, c.cx = 31.2, c.cy = 24.1, c.skew = 0.3;
  c.distortion = {-0.2, 0.05, 0.001, -0.002, 0.0};
  const std::vector<Eigen::Vector3f> rays = c.PixelRays();
  ASSERT_EQ(rays.size(), 64u * 48u);
  double worst = 0;
  for (int y = 0; y < c.height; ++y) {
    for (int x = 0; x < c.width; ++x) {
      const Eigen::Vector3f& r = rays[static_cast<size_t>(y) * c.width + x];
      ASSERT_FLOAT_EQ(r.z(), 1.0f);
      const Eigen::Vector2d back = c.Project(r.cast<double>() * 1.3);  // any depth along the ray
      worst = std::max(worst, (back - Eigen::Vector2d(x, y)).norm());
    }
  }
  EXPECT_LT(worst, 1e-4) << "pixels";
}

}  // namespace
}  // namespace sar
