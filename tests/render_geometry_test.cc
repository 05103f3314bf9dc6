// Rendered geometry against OpenCV: small targets at known 3D points, rendered headless from a
// projector whose principal point lies near the bottom edge; their centroids in the image must
// agree with cv::projectPoints (issue #2: 0.1 px RMS and 0.25 px max without distortion,
// 0.25 px RMS with it).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sar/assets/primitives.h"
#include "sar/scene/scene_renderer.h"
// OpenCV's Eigen bridge must come after Eigen.
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "test_support.h"

namespace sar {
namespace {

PinholeCamera TestProjector(bool distortion) {
  PinholeCamera k;
  k.width = 1280;
  k.height = 800;
  k.fx = 1500.0;
  k.fy = 1480.0;  // fx != fy
  k.cx = 650.3;
  k.cy = 781.7;  // near the bottom edge
  if (distortion) k.distortion = {-0.08, 0.03, 0.0008, -0.0005, 0.0};
  return k;
}

struct Measured {
  std::vector<Eigen::Vector2d> expected, found;
  Image image;
};

// Targets on a grid of projector pixels, on the bench (z = 0) and 60 mm above it, each a square
// of ~8 px facing the projector (constant depth, so its image is an exact parallelogram).
Measured RenderTargets(const PinholeCamera& k) {
  const Pose workbench_from_projector = LookAt({0.05, -0.40, 1.0}, {0.0, 0.05, 0.0}, {0, 1, 0});
  const Pose projector_from_workbench = workbench_from_projector.Inverse();
  std::vector<MeshPrimitive> squares;
  std::vector<cv::Point3d> points;
  // Sub-pixel positions: a target centred on a pixel centre rasterises symmetrically and would
  // hide any error.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> frac(0.0, 1.0);
  int i = 0;
  for (double v = 60; v < k.height - 40; v += 110) {
    for (double u = 60; u < k.width - 40; u += 130, ++i) {
      const Eigen::Vector3d ray_p = *k.Unproject({u + frac(rng), v + frac(rng)});
      const Eigen::Vector3d ray_w = workbench_from_projector.RotationMatrix() * ray_p;
      const Eigen::Vector3d origin = workbench_from_projector.translation();
      const double z = (i % 2) ? 0.06 : 0.0;
      const Eigen::Vector3d p_w = origin + ray_w * ((z - origin.z()) / ray_w.z());
      const Eigen::Vector3d p_p = projector_from_workbench * p_w;
      const double half = 4.0 * p_p.z() / k.fx;  // 4 px
      MeshPrimitive q = MakeQuad(static_cast<float>(2 * half), static_cast<float>(2 * half));
      // Quad in the projector's x-y plane at depth p_p.z(), expressed in the workbench frame.
      Eigen::Affine3d t = Eigen::Affine3d::Identity();
      t.linear() = workbench_from_projector.RotationMatrix();
      t.translation() = p_w;
      squares.push_back(Transformed(q, t.cast<float>()));
      points.emplace_back(p_w.x(), p_w.y(), p_w.z());
    }
  }
  Scene scene;
  SceneObject obj;
  obj.mesh = std::make_shared<const Mesh>(MakeMesh(std::move(squares)));
  scene.objects.push_back(obj);

  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  View view{k, projector_from_workbench, {}};
  Measured m;
  m.image = renderer.Render(scene, view);

  cv::Mat rvec, tvec, r;
  cv::eigen2cv(projector_from_workbench.RotationMatrix(), r);
  cv::Rodrigues(r, rvec);
  cv::eigen2cv(projector_from_workbench.translation(), tvec);
  const cv::Matx33d kk(k.fx, k.skew, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const Distortion& d = k.distortion;
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, rvec, tvec, kk, cv::Vec<double, 5>(d.k1, d.k2, d.p1, d.p2, d.k3), expected);
  for (const cv::Point2d& e : expected) {
    // Intensity-weighted centroid in a window around the expected position.
    double sw = 0, su = 0, sv = 0;
    for (int y = static_cast<int>(e.y) - 12; y <= static_cast<int>(e.y) + 12; ++y) {
      for (int x = static_cast<int>(e.x) - 12; x <= static_cast<int>(e.x) + 12; ++x) {
        if (x < 0 || y < 0 || x >= m.image.width || y >= m.image.height) continue;
        const double w = m.image.at(x, y)[0] / 255.0;
        sw += w, su += w * x, sv += w * y;
      }
    }
    m.expected.emplace_back(e.x, e.y);
    m.found.emplace_back(sw > 0 ? Eigen::Vector2d(su / sw, sv / sw) : Eigen::Vector2d(-1e3, -1e3));
  }
  return m;
}

void Report(const char* name, const Measured& m, double* rms, double* worst) {
  double sum2 = 0;
  *worst = 0;
  for (size_t i = 0; i < m.found.size(); ++i) {
    const double e = (m.found[i] - m.expected[i]).norm();
    sum2 += e * e;
    *worst = std::max(*worst, e);
  }
  *rms = std::sqrt(sum2 / static_cast<double>(m.found.size()));
  std::cout << "[ figures  ] " << name << ": " << m.found.size() << " targets, centroid vs cv::projectPoints: RMS "
            << *rms << " px, max " << *worst << " px\n";
}

// Marks the expected positions (red crosses) on the rendered image, for people to look at.
void SaveOverlay(const Measured& m, const std::string& path) {
  Image img = m.image;
  for (const auto& e : m.expected) {
    for (int d = -9; d <= 9; ++d) {
      for (auto [x, y] : {std::pair{static_cast<int>(std::lround(e.x())) + d, static_cast<int>(std::lround(e.y()))},
                          {static_cast<int>(std::lround(e.x())), static_cast<int>(std::lround(e.y())) + d}}) {
        if (std::abs(d) < 6 || x < 0 || y < 0 || x >= img.width || y >= img.height) continue;
        uint8_t* p = img.at(x, y);
        p[0] = 255, p[1] = 40, p[2] = 40;
      }
    }
  }
  SavePng(path, img);
}

TEST(RenderGeometry, TargetsLandWhereOpenCvProjectsThem) {
  const Measured m = RenderTargets(TestProjector(false));
  ASSERT_GE(m.found.size(), 50u);
  double rms = 0, worst = 0;
  Report("no distortion", m, &rms, &worst);
  SaveOverlay(m, test::OutputDir() + "/geometry_targets.png");
  EXPECT_LE(rms, 0.1);
  EXPECT_LE(worst, 0.25);
}

TEST(RenderGeometry, TargetsLandWhereOpenCvProjectsThemWithDistortion) {
  const Measured m = RenderTargets(TestProjector(true));
  double rms = 0, worst = 0;
  Report("with distortion", m, &rms, &worst);
  SaveOverlay(m, test::OutputDir() + "/geometry_targets_distorted.png");
  EXPECT_LE(rms, 0.25);
}

}  // namespace
}  // namespace sar
