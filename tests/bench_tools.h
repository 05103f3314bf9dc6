// Tools that are none of the demo's parts, for the benches that put unknown objects on the bench
// (recognition_bench, verification_reliability): a screwdriver, a spanner, a mug and a carton,
// each lying on z = 0 in its own frame.
#pragma once

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/assets/primitives.h"

namespace sar::bench {

inline const std::vector<std::string> kTools = {"screwdriver", "spanner", "mug", "carton"};

inline Eigen::Affine3f At(float x, float y, float z) { return Eigen::Affine3f(Eigen::Translation3f(x, y, z)); }

inline Mesh Tool(const std::string& name) {
  std::vector<MeshPrimitive> p;
  const Eigen::Vector4f red(0.7f, 0.1f, 0.1f, 1), steel(0.7f, 0.7f, 0.72f, 1), white(0.85f, 0.85f, 0.8f, 1);
  Eigen::Affine3f along_x = Eigen::Affine3f(Eigen::AngleAxisf(static_cast<float>(M_PI / 2), Eigen::Vector3f::UnitY()));
  if (name == "screwdriver") {
    p.push_back(Colored(Transformed(MakeCylinder(0.014f, 0.10f, 24), At(-0.05f, 0, 0.014f) * along_x), red));
    p.push_back(Colored(Transformed(MakeCylinder(0.003f, 0.08f, 12), At(0.04f, 0, 0.014f) * along_x), steel));
  } else if (name == "spanner") {
    p.push_back(Colored(Transformed(MakeBox({0.15f, 0.016f, 0.006f}), At(0, 0, 0.003f)), steel));
    p.push_back(Colored(Transformed(MakeCylinder(0.016f, 0.006f, 24), At(0.075f, 0, 0.003f)), steel));
  } else if (name == "mug") {
    p.push_back(Colored(Transformed(MakeCylinder(0.04f, 0.095f, 48), At(0, 0, 0.0475f)), white));
    p.push_back(Colored(Transformed(MakeBox({0.012f, 0.03f, 0.05f}), At(0.046f, 0, 0.05f)), white));
  } else {
    p.push_back(Colored(Transformed(MakeBox({0.065f, 0.065f, 0.03f}), At(0, 0, 0.015f)), white));
  }
  return MakeMesh(std::move(p), Eigen::Vector4f::Ones(), name);
}

/// The albedo the twin gives a tool.
inline Eigen::Vector3d ToolAlbedo(const std::string& name) {
  return name == "screwdriver" ? Eigen::Vector3d(0.7, 0.1, 0.1) : Eigen::Vector3d(0.8, 0.8, 0.78);
}

}  // namespace sar::bench
