// The outline of a box: its 12 edges bright green, its faces very dark blue, checked per vertex
// against the box's true edges.
#include "sar/recon/outline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/recon/scan_eval.h"

namespace sar::recon {
namespace {

const Eigen::Vector3f kHalf(0.05f, 0.03f, 0.02f);  // a 10 x 6 x 4 cm box

// Distance from a point on the box's surface to the nearest of its 12 edges.
float EdgeDistance(const Eigen::Vector3f& p) {
  float best = 1e9f;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(std::abs(p[i]) - kHalf[i]) > 1e-5f) continue;  // not on a face normal to axis i
    for (int j = 0; j < 3; ++j) {
      if (j != i) best = std::min(best, kHalf[j] - std::abs(p[j]));
    }
  }
  return best;
}

TEST(Outline, MarksTheTwelveEdgesOfABoxAndNothingElse) {
  const Mesh box = MakeMesh({MakeBox(2 * kHalf)});
  OutlineOptions o;
  const CurvatureMesh out = ComputeOutline(box, o);
  const auto& pos = out.mesh.positions;
  ASSERT_GT(pos.size(), 5000u);
  int near = 0, near_green = 0, far = 0, far_blue = 0;
  for (size_t i = 0; i < pos.size(); ++i) {
    const float d = EdgeDistance(pos[i]);
    ASSERT_LT(d, 1e8f) << "vertex off the surface";
    if (d < 0.25 * o.radius_m) ++near, near_green += out.edge[i];
    if (d > o.radius_m) ++far, far_blue += !out.edge[i];
  }
  std::printf("[ figures  ] %zu vertices: %d/%d within %.1f mm of an edge green, %d/%d beyond %.1f mm dark blue\n",
              pos.size(),
              near_green,
              near,
              0.25e3 * o.radius_m,
              far_blue,
              far,
              1e3 * o.radius_m);
  EXPECT_EQ(near_green, near);
  EXPECT_EQ(far_blue, far);
  // Along each of the 12 edges, the vertex nearest to each of 25 points is green.
  int edges_covered = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int s1 : {-1, 1}) {
      for (int s2 : {-1, 1}) {
        int green = 0;
        for (int k = 0; k < 25; ++k) {
          Eigen::Vector3f p;
          const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
          p[axis] = kHalf[axis] * (-1 + 2 * (k + 0.5f) / 25);
          p[a1] = s1 * kHalf[a1], p[a2] = s2 * kHalf[a2];
          size_t best = 0;
          for (size_t i = 1; i < pos.size(); ++i) {
            if ((pos[i] - p).squaredNorm() < (pos[best] - p).squaredNorm()) best = i;
          }
          green += out.edge[best];
          EXPECT_EQ(out.mesh.colors[best], o.edge_color);
        }
        edges_covered += green == 25;
      }
    }
  }
  EXPECT_EQ(edges_covered, 12);
  // Faces: a vertex at the centre of each face is dark blue.
  for (int i = 0; i < 3; ++i) {
    for (int s : {-1, 1}) {
      Eigen::Vector3f c = Eigen::Vector3f::Zero();
      c[i] = s * kHalf[i];
      size_t best = 0;
      for (size_t v = 1; v < pos.size(); ++v) {
        if ((pos[v] - c).squaredNorm() < (pos[best] - c).squaredNorm()) best = v;
      }
      EXPECT_FALSE(out.edge[best]);
      EXPECT_EQ(out.mesh.colors[best], o.face_color);
    }
  }
}

TEST(Outline, WritesGlbAndPlyThatReadBackWithTheirColours) {
  OutlineOptions o;
  o.max_edge_m = 0.004;
  const CurvatureMesh out = ComputeOutline(MakeMesh({MakeBox(2 * kHalf)}), o);
  const Mesh m = ToMesh(out, "box outline");
  const std::string dir = ::testing::TempDir();
  SaveGlb(dir + "/outline.glb", m);
  SavePly(dir + "/outline.ply", m);
  for (const std::string name : {"/outline.glb", "/outline.ply"}) {
    const Mesh back = LoadMesh(dir + name);
    ASSERT_EQ(back.VertexCount(), out.mesh.positions.size()) << name;
    ASSERT_EQ(back.TriangleCount(), out.mesh.indices.size() / 3) << name;
    int green = 0;
    for (const auto& p : back.primitives) {
      ASSERT_EQ(p.colors.size(), p.positions.size()) << name;
      for (const auto& c : p.colors) green += c.y() > 0.9f;
    }
    EXPECT_EQ(green, std::count(out.edge.begin(), out.edge.end(), true)) << name;
  }
}

TEST(Outline, AsATextureEveryVertexSamplesItsClassColour) {
  OutlineOptions o;
  o.max_edge_m = 0.004;
  const CurvatureMesh out = ComputeOutline(MakeMesh({MakeBox(2 * kHalf)}), o);
  const std::string path = ::testing::TempDir() + "/outline_texture.glb";
  SaveGlb(path, ToTexturedMesh(out, o, "box outline"));
  const Mesh back = LoadMesh(path);
  ASSERT_EQ(back.textures.size(), 1u);
  ASSERT_EQ(back.primitives.size(), 1u);
  const MeshPrimitive& p = back.primitives[0];
  ASSERT_EQ(p.uvs.size(), out.mesh.positions.size());
  ASSERT_GE(p.material, 0);
  EXPECT_EQ(back.materials[p.material].texture, 0);
  const Image& ramp = back.textures[0];
  int wrong = 0;
  for (size_t i = 0; i < p.uvs.size(); ++i) {
    // The texel under the vertex (nearest), as a viewer samples it.
    const int x = std::clamp(static_cast<int>(p.uvs[i].x() * ramp.width), 0, ramp.width - 1);
    const bool green = ramp.at(x, ramp.height / 2)[1] > 200;
    wrong += green != out.edge[i];
  }
  EXPECT_EQ(wrong, 0);
}

TEST(Outline, SubdividesWithoutCracks) {
  const MeshPrimitive m = WeldAndSubdivide(MakeMesh({MakeBox(2 * kHalf)}), 0.003);
  // Closed: every edge is shared by exactly two faces.
  std::map<std::pair<uint32_t, uint32_t>, int> uses;
  for (size_t i = 0; i < m.indices.size(); i += 3) {
    for (int k = 0; k < 3; ++k) {
      const auto e = std::minmax(m.indices[i + k], m.indices[i + (k + 1) % 3]);
      ++uses[{e.first, e.second}];
      EXPECT_LE((m.positions[e.first] - m.positions[e.second]).norm(), 0.003f + 1e-6f);
    }
  }
  for (const auto& [e, n] : uses) ASSERT_EQ(n, 2) << "edge " << e.first << "-" << e.second;
}

TEST(Outline, AMeshWithoutFacesIsAnInputError) {
  Mesh empty;
  empty.source = "empty.glb";
  empty.primitives.emplace_back();
  EXPECT_THROW(ComputeOutline(empty, OutlineOptions()), InputError);
}

// The checks' own measure of completeness (scan_eval.h): what a view from outside sees of a true
// surface, on shapes whose answer is known.
TEST(ScanEval, OuterSamplesAreWhatAViewFromOutsideSees) {
  // A 40 mm cube with a 37 mm one inside it: its faces 1.5 mm under the outer ones, as where the
  // solids of an assembly lie one in another.
  const Mesh nested = MakeMesh({MakeBox(Eigen::Vector3f::Constant(0.04f)), MakeBox(Eigen::Vector3f::Constant(0.037f))});
  std::vector<Eigen::Vector3f> ps, ns;
  SampleSurface(nested, 0.001, &ps, &ns);
  const std::vector<Eigen::Vector3f> outer = OuterSamples(nested, ps, ns);
  const auto on_outside = [](const Eigen::Vector3f& p) { return p.cwiseAbs().maxCoeff() > 0.0195f; };
  const auto outside = static_cast<size_t>(std::count_if(ps.begin(), ps.end(), on_outside));
  EXPECT_EQ(std::count_if(outer.begin(), outer.end(), on_outside), static_cast<long>(outer.size()))
      << "an inner cube's face taken for outer";
  EXPECT_GE(outer.size(), outside * 99 / 100) << "of " << outside << " samples on the outer cube";

  // A tray (five boxes: the walls stand on the floor): its inside shows through its open top,
  // the floor's top under the walls shows nowhere (but within 1 mm of the outside, where a view
  // at a grazing angle is within the buffer's slack of it).
  const float wall = 0.0025f;
  const Mesh tray = MakeTray({0.06f, 0.04f, 0.03f}, wall);
  SampleSurface(tray, 0.001, &ps, &ns);
  const std::vector<Eigen::Vector3f> seen = OuterSamples(tray, ps, ns);
  const auto at_floor = [&](const Eigen::Vector3f& p) { return std::abs(p.z() - wall) < 1e-5f; };
  const auto inside = [&](const Eigen::Vector3f& p) {
    return std::abs(p.x()) < 0.03f - wall && std::abs(p.y()) < 0.02f - wall;
  };
  size_t floor_inside = 0, floor_under_walls = 0, seen_inside = 0, seen_under_walls = 0;
  // Not within 1 mm of either face of a wall.
  const auto deep = [&](const Eigen::Vector3f& p) {
    const float dx = 0.03f - std::abs(p.x()), dy = 0.02f - std::abs(p.y());
    const float from_face = std::min({dx, dy, std::abs(dx - wall), std::abs(dy - wall)});
    return from_face > 0.001f || inside(p);
  };
  for (const Eigen::Vector3f& p : ps)
    if (at_floor(p) && deep(p)) ++(inside(p) ? floor_inside : floor_under_walls);
  for (const Eigen::Vector3f& p : seen)
    if (at_floor(p) && deep(p)) ++(inside(p) ? seen_inside : seen_under_walls);
  EXPECT_GT(floor_under_walls, 100u);
  EXPECT_EQ(seen_under_walls, 0u) << "of " << floor_under_walls << " samples between the walls and the floor";
  EXPECT_GE(seen_inside, floor_inside * 99 / 100) << "of " << floor_inside << " on the floor inside";
}

}  // namespace
}  // namespace sar::recon
