#include "sar/gfx/renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "sar/assets/primitives.h"
#include "sar/gfx/platform.h"

namespace sar::gfx {
namespace {

// A cube of side 1 at the origin, flat-shaded (split vertices), white.
Mesh Cube() { return MakeMesh({MakeBox({1, 1, 1})}); }

class RendererTest : public ::testing::Test {
 protected:
  void SetUp() override {
    platform_ = CreatePlatform();
    platform_->MakeCurrent();
    renderer_ = std::make_unique<Renderer>();
    // A simple symmetric perspective looking at the cube from (2, 1.5, 3), GL conventions.
    const Eigen::Vector3f eye(2, 1.5f, 3), up(0, 1, 0);
    const Eigen::Vector3f f = (-eye).normalized(), s = f.cross(up).normalized(), u = s.cross(f);
    Eigen::Matrix4d view = Eigen::Matrix4d::Identity();
    view.block<1, 3>(0, 0) = s.cast<double>().transpose();
    view.block<1, 3>(1, 0) = u.cast<double>().transpose();
    view.block<1, 3>(2, 0) = -f.cast<double>().transpose();
    view.block<3, 1>(0, 3) = -(view.topLeftCorner<3, 3>() * eye.cast<double>());
    Eigen::Matrix4d proj = Eigen::Matrix4d::Zero();
    const double t = 1.0 / std::tan(0.35), n = 0.1, fa = 10;
    proj(0, 0) = t, proj(1, 1) = t, proj(2, 2) = -(fa + n) / (fa - n), proj(2, 3) = -2 * fa * n / (fa - n),
            proj(3, 2) = -1;
    renderer_->SetCamera(view, proj);
  }

  Image Render(Shading shading) {
    RenderTarget target(200, 200, 4);
    target.BeginDraw();
    GpuMesh mesh(Cube());
    DrawStyle style;
    style.shading = shading;
    style.color = {0, 1, 0, 1};
    renderer_->Draw(mesh, Eigen::Matrix4d::Identity(), style);
    return target.Read();
  }

  static int LitPixels(const Image& img) {
    int n = 0;
    for (size_t i = 0; i < img.rgba.size(); i += 4) n += img.rgba[i + 1] > 64;
    return n;
  }

  std::unique_ptr<Platform> platform_;
  std::unique_ptr<Renderer> renderer_;
};

TEST_F(RendererTest, ShadingModesDrawWhatTheySay) {
  const Image unlit = Render(Shading::kUnlit);
  const Image lit = Render(Shading::kLit);
  const Image wire = Render(Shading::kWireframe);
  const Image outline = Render(Shading::kOutline);
  // Unlit: the cube's centre is full green; lit: darker than unlit, faces differ in brightness.
  EXPECT_EQ(unlit.at(100, 100)[1], 255);
  EXPECT_LT(lit.at(100, 100)[1], 255);
  EXPECT_GT(lit.at(100, 100)[1], 60);
  const int filled = LitPixels(unlit);
  EXPECT_GT(filled, 5000);
  // Wireframe and outline draw thin lines only; the outline hides the 3 back edges, so it has
  // fewer lit pixels than the wireframe, which also draws the face diagonals and back edges.
  EXPECT_LT(LitPixels(wire), filled / 3);
  EXPECT_LT(LitPixels(outline), LitPixels(wire));
  EXPECT_GT(LitPixels(outline), 300);  // 9 visible edges of ~50-100 px
  EXPECT_LT(outline.at(100, 100)[1], 64) << "outline must not fill the faces";
}

TEST_F(RendererTest, DrawLinesAppearsAndIsDepthTested) {
  RenderTarget target(200, 200, 1);
  target.BeginDraw();
  GpuMesh mesh(Cube());
  DrawStyle style;
  style.color = {0, 0, 1, 1};
  renderer_->Draw(mesh, Eigen::Matrix4d::Identity(), style);
  // A vertical red line through the cube's centre, behind the cube (hidden), and one in front.
  renderer_->DrawLines({{0, -0.3f, -2}, {0, 0.3f, -2}, {1.2f, 0, 1.2f}, {1.2f, 0.5f, 1.2f}}, {1, 0, 0, 1});
  const Image img = target.Read();
  int red = 0;
  for (size_t i = 0; i < img.rgba.size(); i += 4) red += img.rgba[i] > 128;
  EXPECT_GT(red, 5);
  EXPECT_EQ(img.at(100, 100)[0], 0) << "the hidden line must not show through the cube";
}

TEST_F(RendererTest, RemapWithIdentityMapCopiesTheImage) {
  RenderTarget canvas(64, 48, 1), out(64, 48, 1);
  canvas.BeginDraw({0.2f, 0.4f, 0.6f, 1});
  std::vector<float> map(64 * 48 * 2);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u)
      map[2 * (v * 64 + u)] = static_cast<float>(u), map[2 * (v * 64 + u) + 1] = static_cast<float>(v);
  map[0] = -1e9f;  // an invalid ray renders black
  renderer_->Remap(canvas, map, out);
  const Image img = out.Read();
  EXPECT_EQ(img.at(0, 0)[2], 0);
  EXPECT_NEAR(img.at(10, 10)[2], 153, 1);
  EXPECT_NEAR(img.at(63, 47)[1], 102, 1);
}

}  // namespace
}  // namespace sar::gfx

namespace sar::gfx {
namespace {

TEST_F(RendererTest, GeometryOutputsAndDepthReadBack) {
  // The cube seen from (2, 1.5, 3): its nearest corner (0.5, 0.5, 0.5) faces the camera.
  RenderTarget positions(200, 200, 1, PixelFormat::kRgba32F), normals(200, 200, 1);
  GpuMesh mesh(Cube());
  DrawStyle style;
  style.output = Output::kWorkbenchPosition;
  positions.BeginDraw({0, 0, 0, 0});
  renderer_->Draw(mesh, Eigen::Matrix4d::Identity(), style);
  const std::vector<float> p = positions.ReadFloats();
  const std::vector<float> depth = positions.ReadDepth();
  style.output = Output::kWorkbenchNormal;
  normals.BeginDraw({0, 0, 0, 0});
  renderer_->Draw(mesh, Eigen::Matrix4d::Identity(), style);
  const Image n = normals.Read();
  const size_t c = (100 * 200 + 100);
  // Every drawn position lies on the cube's surface (one coordinate at +-0.5).
  const Eigen::Vector3f pc(p[c * 4], p[c * 4 + 1], p[c * 4 + 2]);
  EXPECT_NEAR(pc.cwiseAbs().maxCoeff(), 0.5f, 1e-4f);
  EXPECT_EQ(p[c * 4 + 3], 1.0f);
  EXPECT_EQ(p[3], 0.0f) << "background stays empty";
  EXPECT_LT(depth[c], 1.0f);
  EXPECT_EQ(depth[0], 1.0f);
  // The normal there is the axis of the face that coordinate belongs to, encoded 0.5 + 0.5 n.
  int axis = 0;
  pc.cwiseAbs().maxCoeff(&axis);
  EXPECT_NEAR(n.at(100, 100)[axis], pc[axis] > 0 ? 255 : 0, 1);
}

}  // namespace
}  // namespace sar::gfx
