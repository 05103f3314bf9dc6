#include "sar/scene/scene.h"

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <iostream>

#include "sar/core/error.h"
#include "sar/scene/scene_renderer.h"
#include "test_support.h"

namespace sar {
namespace {

std::string WriteScene(const std::string& name, const std::string& text) {
  const std::string path = test::OutputDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

InputError ExpectError(const std::string& path) {
  try {
    LoadScene(path);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << path;
  return InputError({}, "");
}

const std::string kBox = test::AssimpModel("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb");

TEST(Scene, LoadsObjectsWithPosesStylesAndSharedMeshes) {
  const std::string path =
      WriteScene("ok.yaml",
                 "version: 1\n"
                 "background: [0, 0, 0.1]\n"
                 "objects:\n"
                 "  - name: a\n"
                 "    mesh: " +
                     kBox +
                     "\n"
                     "    scale: 0.05\n"
                     "    workbench_from_object: {translation: [0.1, 0.2, 0], rotation_deg: [0, 0, 90]}\n"
                     "    shading: outline\n"
                     "    color: [0, 1, 0]\n"
                     "  - mesh: " +
                     kBox +
                     "\n"
                     "    visible: false\n");
  const Scene s = LoadScene(path);
  ASSERT_EQ(s.objects.size(), 2u);
  EXPECT_EQ(s.objects[0].name, "a");
  EXPECT_DOUBLE_EQ(s.objects[0].scale, 0.05);
  EXPECT_EQ(s.objects[0].style.shading, gfx::Shading::kOutline);
  EXPECT_NEAR(s.objects[0].workbench_from_object.translation().y(), 0.2, 1e-12);
  EXPECT_FALSE(s.objects[1].visible);
  EXPECT_EQ(s.objects[0].mesh.get(), s.objects[1].mesh.get()) << "one mesh file, one copy";
  EXPECT_FLOAT_EQ(s.background[2], 0.1f);
}

// A scene that names one mesh file many times loads it once and uploads it once.
TEST(Scene, ManyReferencesToOneMeshLoadAndUploadOnce) {
  std::string text = "version: 1\nobjects:\n";
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    text += "  - {mesh: " + kBox + ", scale: 0.01, workbench_from_object: {translation: [" +
            std::to_string((i % 50) * 0.02 - 0.5) + ", " + std::to_string((i / 50) * 0.02) + ", 0]}}\n";
  }
  const std::string path = WriteScene("many_references.yaml", text);
  const auto t0 = std::chrono::steady_clock::now();
  const Scene s = LoadScene(path);
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_EQ(s.objects.size(), static_cast<size_t>(n));
  for (const SceneObject& o : s.objects) ASSERT_EQ(o.mesh.get(), s.objects[0].mesh.get());
  EXPECT_EQ(s.objects[0].mesh.use_count(), n) << "no other copy of the mesh is kept";

  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  PinholeCamera k;
  k.width = 320, k.height = 240, k.fx = k.fy = 300, k.cx = 160, k.cy = 120;
  const View view{k, Pose(Eigen::Quaterniond(0, 1, 0, 0), {0, 0.4, 1.5}), {0.05, 5.0}};
  const Image img = renderer.Render(s, view);
  const auto t2 = std::chrono::steady_clock::now();
  EXPECT_EQ(renderer.cached_meshes(), 1u) << "one GPU copy for every reference";
  int lit = 0;
  for (size_t i = 0; i < img.rgba.size(); i += 4) lit += img.rgba[i] + img.rgba[i + 1] + img.rgba[i + 2] > 0;
  EXPECT_GT(lit, 100) << "the boxes were drawn";
  std::cout << "[ figures  ] " << n << " references to one mesh: load "
            << std::chrono::duration<double>(t1 - t0).count() << " s, upload and draw "
            << std::chrono::duration<double>(t2 - t1).count() << " s\n";
}

TEST(Scene, ErrorsNameFileLineAndKey) {
  auto e = ExpectError(WriteScene("e1.yaml", "version: 1\nobjects:\n  - mesh: " + kBox + "\n    shadng: lit\n"));
  EXPECT_EQ(e.where().line, 4);
  EXPECT_EQ(e.where().key, "objects[0].shadng");
  EXPECT_NE(std::string(e.what()).find("did you mean 'shading'"), std::string::npos);

  e = ExpectError(WriteScene("e2.yaml", "version: 1\nobjects:\n  - mesh: no_such_part.glb\n"));
  EXPECT_EQ(e.where().line, 3);
  EXPECT_EQ(e.where().key, "objects[0].mesh");
  EXPECT_NE(std::string(e.what()).find("no_such_part.glb"), std::string::npos);

  e = ExpectError(WriteScene("e3.yaml", "version: 1\nobjects:\n  - mesh: " + kBox + "\n    shading: glossy\n"));
  EXPECT_EQ(e.where().line, 4);
  EXPECT_NE(std::string(e.what()).find("unlit, lit, wireframe or outline"), std::string::npos);

  e = ExpectError(WriteScene("e4.yaml", "version: 2\nobjects: []\n"));
  EXPECT_EQ(e.where().key, "version");

  e = ExpectError(WriteScene("e5.yaml", "version: 1\nobjects:\n  - mesh: " + kBox + "\n    color: [2, 0, 0]\n"));
  EXPECT_EQ(e.where().key, "objects[0].color");

  e = ExpectError(WriteScene("e6.yaml", "version: 1\nobjects:\n  - mesh: " + kBox + "\n    scale: -1\n"));
  EXPECT_EQ(e.where().key, "objects[0].scale");
}

}  // namespace
}  // namespace sar
