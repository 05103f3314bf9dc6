#include "sar/gfx/platform.h"

#include <gtest/gtest.h>

#include <cstdlib>

#include "sar/core/error.h"
#include "sar/gfx/renderer.h"

namespace sar::gfx {
namespace {

Mesh Triangle() {
  Mesh m;
  MeshPrimitive p;
  p.positions = {{-0.5f, -0.5f, 0}, {0.5f, -0.5f, 0}, {0, 0.5f, 0}};
  p.indices = {0, 1, 2};
  FinishPrimitive(p, "triangle");
  m.primitives.push_back(p);
  return m;
}

// Renders a red triangle with identity matrices (clip = object) into a 64x64 target.
Image RenderTriangle(Platform& platform) {
  platform.MakeCurrent();
  Renderer renderer;
  GpuMesh mesh(Triangle());
  RenderTarget target(64, 64, 4);
  target.BeginDraw();
  DrawStyle style;
  style.color = {1, 0, 0, 1};
  renderer.Draw(mesh, Eigen::Matrix4d::Identity(), style);
  return target.Read();
}

TEST(Platform, EglAndOsMesaGiveCoreContextsThatRenderTheSameImage) {
  auto egl = CreatePlatform({PlatformKind::kEgl});
  auto osmesa = CreatePlatform({PlatformKind::kOsMesa});
  std::cout << "[ platform ] " << egl->Describe() << "\n[ platform ] " << osmesa->Describe() << "\n";
  EXPECT_NE(egl->Describe().find("4.5"), std::string::npos);
  EXPECT_NE(osmesa->Describe().find("4.5"), std::string::npos);
  const Image a = RenderTriangle(*egl);
  const Image b = RenderTriangle(*osmesa);
  // Centre red, corner black; image top row first (the apex of the triangle is at the top).
  EXPECT_EQ(a.at(32, 40)[0], 255);
  EXPECT_EQ(a.at(32, 40)[1], 0);
  EXPECT_EQ(a.at(2, 2)[0], 0);
  EXPECT_EQ(a.at(32, 22)[0], 255);  // below the apex (row 16), inside
  EXPECT_EQ(a.at(32, 12)[0], 0);    // above the apex
  EXPECT_EQ(a.at(32, 60)[0], 0);    // below the base
  int max_diff = 0;
  for (size_t i = 0; i < a.rgba.size(); ++i) max_diff = std::max(max_diff, std::abs(a.rgba[i] - b.rgba[i]));
  EXPECT_LE(max_diff, 1);
  // Switching back and forth keeps working (the GL table follows the current platform).
  EXPECT_EQ(RenderTriangle(*egl).rgba, a.rgba);
}

TEST(Platform, AutoPicksAHeadlessPlatform) {
  auto p = CreatePlatform({PlatformKind::kAuto});
  EXPECT_TRUE(p->kind() == PlatformKind::kEgl || p->kind() == PlatformKind::kOsMesa);
  EXPECT_FALSE(p->HasWindow());
}

TEST(Platform, WindowWithoutDisplayIsAClearError) {
  if (std::getenv("DISPLAY") || std::getenv("WAYLAND_DISPLAY")) GTEST_SKIP() << "a display is present";
  try {
    CreatePlatform({PlatformKind::kWindow});
    FAIL() << "a window opened without a display";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--platform egl"), std::string::npos) << e.what();
  }
}

TEST(Platform, ParseNames) {
  EXPECT_EQ(ParsePlatformKind("osmesa"), PlatformKind::kOsMesa);
  EXPECT_THROW(ParsePlatformKind("vulkan"), InputError);
}

}  // namespace
}  // namespace sar::gfx
