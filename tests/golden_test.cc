// Golden image: the Khronos BoxTextured sample (a real glTF written by COLLADA2GLTF, from
// Debian's assimp-testmodels), textured and lit, rendered headless.
//
// Tolerance: Mesa llvmpipe is deterministic, so on this machine the image matches exactly; other
// drivers (a GPU's EGL) rasterise edges and filter textures slightly differently. The test
// allows a mean absolute difference of 1.5 levels and at most 0.5 % of pixels off by more than
// 24 levels in any channel. On failure it writes the actual and the diff image beside the test
// output. SAR_UPDATE_GOLDEN=1 rewrites the golden file (look at it before committing).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "sar/scene/scene_renderer.h"
#include "test_support.h"

namespace sar {
namespace {

TEST(Golden, TexturedGltfBox) {
  Scene scene;
  scene.background = {0.1f, 0.1f, 0.12f, 1.0f};
  SceneObject box;
  box.mesh = std::make_shared<const Mesh>(LoadMesh(test::AssimpModel("glTF2/BoxTextured-glTF/BoxTextured.gltf")));
  box.scale = 0.1;  // a 100 mm cube
  box.workbench_from_object = Pose::FromEulerXyz(0, 0, 0.4, {0, 0, 0.05});
  box.style.shading = gfx::Shading::kLit;
  box.style.ambient = 0.35f;
  scene.objects.push_back(box);

  View view;
  view.intrinsics.width = 320;
  view.intrinsics.height = 240;
  view.intrinsics.fx = view.intrinsics.fy = 420;
  view.intrinsics.cx = 160;
  view.intrinsics.cy = 120;
  view.camera_from_workbench = LookAt({0.25, -0.3, 0.35}, {0, 0, 0.03}, {0, 0, 1}).Inverse();

  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  const Image actual = renderer.Render(scene, view);

  const std::string golden_path = test::SourceDir() + "/tests/golden/box_textured.png";
  if (std::getenv("SAR_UPDATE_GOLDEN")) {
    SavePng(golden_path, actual);
    GTEST_SKIP() << "rewrote " << golden_path;
  }
  ASSERT_TRUE(std::filesystem::exists(golden_path)) << golden_path << " missing; run with SAR_UPDATE_GOLDEN=1";
  const Image golden = LoadImage(golden_path);
  ASSERT_EQ(golden.width, actual.width);
  ASSERT_EQ(golden.height, actual.height);
  Image diff(actual.width, actual.height);
  double sum = 0;
  size_t bad = 0;
  for (size_t i = 0; i < actual.rgba.size(); i += 4) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) {
      const int d = std::abs(actual.rgba[i + c] - golden.rgba[i + c]);
      sum += d;
      worst = std::max(worst, d);
      diff.rgba[i + c] = static_cast<uint8_t>(std::min(255, d * 8));
    }
    diff.rgba[i + 3] = 255;
    bad += worst > 24;
  }
  const double pixels = static_cast<double>(actual.width) * actual.height;
  const double mean = sum / (pixels * 3), bad_fraction = static_cast<double>(bad) / pixels;
  std::cout << "[ figures  ] golden box: mean |diff| " << mean << ", pixels off by > 24: " << 100 * bad_fraction << " %\n";
  const bool ok = mean <= 1.5 && bad_fraction <= 0.005;
  if (!ok) {
    SavePng(test::OutputDir() + "/box_textured.actual.png", actual);
    SavePng(test::OutputDir() + "/box_textured.diff.png", diff);
  }
  EXPECT_TRUE(ok) << "golden mismatch; actual and diff written to " << test::OutputDir();
}

}  // namespace
}  // namespace sar
