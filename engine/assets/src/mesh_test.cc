#include "sar/assets/mesh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "sar/assets/primitives.h"
#include "sar/assets/rests.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "test_support.h"

namespace sar {
namespace {

using test::AssimpModel;

// Real files written by other tools (COLLADA2GLTF, 3ds Max, Blender, ...), from Debian's
// assimp-testmodels.
struct RealFile {
  const char* path;
  size_t min_triangles;
};

class RealFiles : public ::testing::TestWithParam<RealFile> {};

TEST_P(RealFiles, LoadWithFiniteGeometryAndUnitNormals) {
  const Mesh mesh = LoadMesh(AssimpModel(GetParam().path));
  EXPECT_GE(mesh.TriangleCount(), GetParam().min_triangles);
  EXPECT_FALSE(mesh.Bounds().isEmpty());
  for (const auto& p : mesh.primitives) {
    ASSERT_EQ(p.normals.size(), p.positions.size());
    for (const auto& n : p.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-4f);
  }
}

INSTANTIATE_TEST_SUITE_P(Formats,
                         RealFiles,
                         ::testing::Values(RealFile{"glTF2/BoxTextured-glTF/BoxTextured.gltf", 12},
                                           RealFile{"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", 12},
                                           RealFile{"glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf", 12},
                                           RealFile{"glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb", 1000},
                                           RealFile{"OBJ/box.obj", 12},
                                           RealFile{"OBJ/WusonOBJ.obj", 1000},
                                           RealFile{"PLY/cube_binary.ply", 12},
                                           RealFile{"PLY/Wuson.ply", 1000},
                                           RealFile{"STL/Spider_binary.stl", 1000},
                                           RealFile{"STL/Spider_ascii.stl", 1000},
                                           RealFile{"Collada/duck.dae", 1000},
                                           RealFile{"FBX/box.fbx", 12},
                                           RealFile{"FBX/spider.fbx", 1000}));

TEST(Mesh, GltfTextureMaterialAndNodeTransform) {
  const Mesh mesh = LoadMesh(AssimpModel("glTF2/BoxTextured-glTF/BoxTextured.gltf"));
  ASSERT_EQ(mesh.textures.size(), 1u);
  EXPECT_EQ(mesh.textures[0].width, 211);  // CesiumLogoFlat.png
  ASSERT_EQ(mesh.primitives.size(), 1u);
  EXPECT_EQ(mesh.primitives[0].uvs.size(), mesh.primitives[0].positions.size());
  ASSERT_GE(mesh.primitives[0].material, 0);
  EXPECT_EQ(mesh.materials[mesh.primitives[0].material].texture, 0);
  // The box is a unit cube under a node that rotates it (y up -> z up); extents stay 1.
  const Eigen::Vector3f size = mesh.Bounds().sizes();
  EXPECT_NEAR(size.x(), 1.0f, 1e-5f);
  EXPECT_NEAR(size.y(), 1.0f, 1e-5f);
  EXPECT_NEAR(size.z(), 1.0f, 1e-5f);
}

TEST(Mesh, BrokenFilesFromTheCorpusGiveErrorsNotCrashes) {
  for (const char* bad : {"glTF2/MissingBin/BoxTextured.gltf",
                          "glTF2/IndexOutOfRange/IndexOutOfRange.gltf",
                          "glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf",
                          "glTF2/RecursiveNodes/RecursiveNodes.gltf",
                          "glTF2/wrongTypes/badArray.gltf",
                          "glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb"}) {
    try {
      LoadMesh(AssimpModel(bad));
      ADD_FAILURE() << bad << " loaded without an error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

TEST(Mesh, TruncatedAndGarbageFilesGiveClearErrors) {
  const std::string dir = test::OutputDir() + "/truncated";
  std::filesystem::create_directories(dir);
  for (const char* src : {"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb",
                          "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb",
                          "PLY/cube_binary.ply",
                          "PLY/Wuson.ply",
                          "STL/Spider_binary.stl",
                          "FBX/spider.fbx",
                          "OBJ/box.obj",
                          "Collada/duck.dae"}) {
    const std::string bytes = ReadFile(AssimpModel(src));
    const std::string name = std::filesystem::path(src).filename().string();
    for (double frac : {0.0, 0.05, 0.5}) {
      const std::string out = dir + "/" + std::to_string(static_cast<int>(frac * 100)) + "_" + name;
      std::ofstream(out, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() * frac));
      try {
        const Mesh m = LoadMesh(out);
        // A text format cut at a line boundary can still be a valid, smaller mesh; it must then
        // be a proper one.
        EXPECT_GT(m.TriangleCount(), 0u) << out;
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(out), std::string::npos) << e.what();
      }
    }
  }
  const std::string garbage = dir + "/garbage.glb";
  std::ofstream(garbage, std::ios::binary) << "glTF\x02\0\0\0garbage that is not a glb";
  EXPECT_THROW(LoadMesh(garbage), InputError);
  EXPECT_THROW(LoadMesh(dir + "/no_such_file.obj"), InputError);
}

TEST(Mesh, GlbRoundTripAndFeatureEdges) {
  // A unit cube with split (flat) vertices: 24 vertices, 12 triangles, 12 feature edges.
  Mesh cube = MakeMesh({Colored(MakeBox({1, 1, 1}), Eigen::Vector4f(0.2f, 0.8f, 0.3f, 1.0f))},
                       Eigen::Vector4f(0.1f, 0.9f, 0.2f, 1.0f),
                       "green");
  EXPECT_EQ(FeatureEdges(cube).size(), 24u);  // 12 edges, two points each

  const std::string path = test::OutputDir() + "/cube.glb";
  SaveGlb(path, cube);
  const Mesh back = LoadMesh(path);
  ASSERT_EQ(back.primitives.size(), 1u);
  EXPECT_EQ(back.primitives[0].positions, cube.primitives[0].positions);
  EXPECT_EQ(back.primitives[0].indices, cube.primitives[0].indices);
  EXPECT_EQ(back.primitives[0].colors.size(), 24u);
  EXPECT_NEAR(back.materials.at(0).base_color.y(), 0.9f, 1e-6f);
}

// The ways a box can lie on a bench: on each of its six faces, the largest most often; each
// rest settles onto its face, and a box off the origin has its volume's centroid at its middle.
TEST(BenchRests, ABoxLiesOnItsSixFacesTheLargestMostOften) {
  MeshPrimitive box =
      Transformed(MakeBox({0.10f, 0.06f, 0.04f}), Eigen::Affine3f(Eigen::Translation3f(0.01f, 0.02f, 0.03f)));
  const Eigen::Vector3d centroid = VolumeCentroid(box);
  EXPECT_LT((centroid - Eigen::Vector3d(0.01, 0.02, 0.03)).norm(), 1e-6);
  const std::vector<BenchRest> rests = BenchRests(box.positions, centroid);
  ASSERT_EQ(rests.size(), 6u);
  double total = 0;
  for (const BenchRest& r : rests) total += r.share;
  // Of all directions, a few end in lattice-sized dips along the edges, under min_share.
  EXPECT_GT(total, 0.9);
  EXPECT_LE(total, 1.0 + 1e-9);
  // The two largest faces first, then the middle ones, then the ends.
  for (size_t i = 0; i < rests.size(); ++i) {
    const Eigen::Vector3d settled = SettledDown(box.positions, rests[i].down);
    const int axis = i < 2 ? 2 : i < 4 ? 1 : 0;
    EXPECT_GT(std::abs(settled(axis)), std::cos(0.1 * M_PI / 180)) << "rest " << i << ": " << settled.transpose();
    EXPECT_GT(std::abs(rests[i].down(axis)), std::cos(5 * M_PI / 180)) << "rest " << i;
    // Laid so, that face is down.
    const Eigen::Vector3d laid = LaidWithDown(settled) * settled;
    EXPECT_LT((laid - Eigen::Vector3d(0, 0, -1)).norm(), 1e-9);
  }
  EXPECT_GT(rests[1].share, rests[2].share);
  EXPECT_GT(rests[3].share, rests[4].share);
  // An edge is no face: a direction between two faces stays as it is.
  const Eigen::Vector3d edge = Eigen::Vector3d(0, 1, 1).normalized();
  EXPECT_LT((SettledDown({{0, 0, 0}, {0.1f, 0, 0}}, edge) - edge).norm(), 1e-12);
}

}  // namespace
}  // namespace sar
