// Golden image: the Khronos BoxTextured sample (a real glTF written by COLLADA2GLTF, from
// Debian's assimp-testmodels), textured and lit, rendered headless. Tolerances: tests/support/golden.h.
#include "golden.h"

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

  EXPECT_TRUE(test::MatchesGolden(actual, "box_textured"));
}

}  // namespace
}  // namespace sar
