// The scan's stated frame on meshes whose frame is known by construction: the rule finds it
// wherever the part stands on the support and however it is turned.
#include <gtest/gtest.h>

#include <cmath>

#include "sar/assets/primitives.h"
#include "sar/recon/scanner.h"

namespace sar::recon {
namespace {

MeshPrimitive Merge(const std::vector<MeshPrimitive>& parts) {
  MeshPrimitive m;
  for (const MeshPrimitive& p : parts) {
    const auto base = static_cast<uint32_t>(m.positions.size());
    m.positions.insert(m.positions.end(), p.positions.begin(), p.positions.end());
    m.normals.insert(m.normals.end(), p.normals.begin(), p.normals.end());
    for (uint32_t i : p.indices) m.indices.push_back(base + i);
  }
  return m;
}

MeshPrimitive Box(const Eigen::Vector3f& size, const Eigen::Vector3f& at) {
  return Transformed(MakeBox(size), Eigen::Affine3f(Eigen::Translation3f(at)));
}

// Placed on the support turned by `yaw` about z and moved by (dx, dy).
MeshPrimitive Placed(const MeshPrimitive& m, double yaw, float dx, float dy) {
  const Eigen::Affine3f t =
      Eigen::Translation3f(dx, dy, 0) * Eigen::AngleAxisf(static_cast<float>(yaw), Eigen::Vector3f::UnitZ());
  return Transformed(m, t);
}

void ExpectFrame(const StatedFrame& f, double yaw, float dx, float dy, const Eigen::Vector2f& origin_in_part) {
  const Eigen::Vector2f origin = Eigen::Rotation2Df(static_cast<float>(yaw)) * origin_in_part + Eigen::Vector2f(dx, dy);
  EXPECT_NEAR(f.mesh_from_stated.translation().x(), origin.x(), 0.0005);
  EXPECT_NEAR(f.mesh_from_stated.translation().y(), origin.y(), 0.0005);
  EXPECT_NEAR(f.mesh_from_stated.translation().z(), 0, 1e-9);
  const Eigen::Vector3d x = f.mesh_from_stated.rotation() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(x.y(), x.x()), std::remainder(yaw, 2 * M_PI), 0.01) << "x points " << x.transpose();
  EXPECT_NEAR((f.mesh_from_stated.rotation() * Eigen::Vector3d::UnitZ()).z(), 1, 1e-9);
}

// A 10 x 6 cm block with a tower at +x: its shadow is the block's (symmetric both ways), its bulk
// lies to +x. The origin is the block's middle, x towards the tower.
TEST(StatedFrame, XPointsToWhereTheBulkLiesAndTheOriginIsTheShadowsCentroid) {
  const MeshPrimitive part =
      Merge({Box({0.1f, 0.06f, 0.02f}, {0, 0, 0.01f}), Box({0.02f, 0.02f, 0.03f}, {0.03f, 0, 0.035f})});
  for (double yaw : {0.0, 0.6, 2.0, -2.7}) {
    const StatedFrame f = FindStatedFrame(Placed(part, yaw, 0.04f, -0.02f));
    EXPECT_TRUE(f.ambiguous.empty()) << f.ambiguous;
    EXPECT_NEAR(f.area_m2, 0.006, 0.0002);
    ExpectFrame(f, yaw, 0.04f, -0.02f, {0, 0});
  }
}

// A T seen from above (a bar and a stem, all one height): no bulk off the middle, the sign comes
// from the shadow's longer tail, along the stem.
TEST(StatedFrame, AFlatPartTakesItsSignFromItsShadowsTail) {
  const MeshPrimitive part =
      Merge({Box({0.02f, 0.08f, 0.01f}, {0, 0, 0.005f}), Box({0.1f, 0.02f, 0.01f}, {0.06f, 0, 0.005f})});
  // The shadow: 16 + 20 cm2; its centroid along x at (16 * 0 + 20 * 6) / 36 cm.
  for (double yaw : {0.0, 1.1, -0.4}) {
    const StatedFrame f = FindStatedFrame(Placed(part, yaw, -0.01f, 0.03f));
    EXPECT_TRUE(f.ambiguous.empty()) << f.ambiguous;
    const Eigen::Vector3d x = f.mesh_from_stated.rotation() * Eigen::Vector3d::UnitX();
    // The long axis of this T is along the stem; the longer tail of its shadow is the stem's end.
    EXPECT_NEAR(std::atan2(x.y(), x.x()), yaw, 0.02) << "x points " << x.transpose();
    const Eigen::Vector2f origin = Eigen::Rotation2Df(static_cast<float>(yaw)) * Eigen::Vector2f(0.06f * 20 / 36, 0) +
                                   Eigen::Vector2f(-0.01f, 0.03f);
    EXPECT_NEAR(f.mesh_from_stated.translation().x(), origin.x(), 0.0005);
    EXPECT_NEAR(f.mesh_from_stated.translation().y(), origin.y(), 0.0005);
  }
}

// A plain box is the same turned half round: the rule says it cannot tell, and takes the mesh's x.
TEST(StatedFrame, ASymmetricPartIsSaidToBeAmbiguous) {
  const StatedFrame f = FindStatedFrame(Placed(Box({0.1f, 0.06f, 0.02f}, {0, 0, 0.01f}), 0.3, 0, 0));
  EXPECT_NE(f.ambiguous.find("symmetric"), std::string::npos) << f.ambiguous;
  const Eigen::Vector3d x = f.mesh_from_stated.rotation() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(x.y(), x.x()), 0.3, 0.01);
  const StatedFrame round = FindStatedFrame(MakeCylinder(0.03f, 0.02f, 64));
  EXPECT_NE(round.ambiguous.find("no long axis"), std::string::npos) << round.ambiguous;
  EXPECT_TRUE(FindStatedFrame(MeshPrimitive()).ambiguous.empty());
}

}  // namespace
}  // namespace sar::recon
