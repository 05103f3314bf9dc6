#pragma once
// Meshes made in code: the project's own, license-clean parts (content/), test targets and
// benchmark loads. Sizes in metres; each primitive is centred on its own origin.

#include <Eigen/Geometry>

#include "sar/assets/mesh.h"

namespace sar {

/// A box with the given edge lengths, flat-shaded (split vertices per face), z from -size.z/2.
MeshPrimitive MakeBox(const Eigen::Vector3f& size);
/// A cylinder along z (from -height/2 to +height/2), smooth sides, flat caps.
MeshPrimitive MakeCylinder(float radius, float height, int segments);
/// A UV sphere: 2 * rings * segments triangles (minus the poles' degenerate ones).
MeshPrimitive MakeUvSphere(float radius, int rings, int segments);
/// A flat square in the z = 0 plane, normal +z.
MeshPrimitive MakeQuad(float size_x, float size_y);

/// Applies `transform` to a primitive's positions and normals.
MeshPrimitive Transformed(MeshPrimitive p, const Eigen::Affine3f& transform);
/// Fills every vertex colour with `rgba`.
MeshPrimitive Colored(MeshPrimitive p, const Eigen::Vector4f& rgba);

/// A one-material mesh of the given primitives.
Mesh MakeMesh(std::vector<MeshPrimitive> primitives,
              const Eigen::Vector4f& base_color = Eigen::Vector4f::Ones(),
              const std::string& material_name = "default");

/// A tray open at the top: a floor and four walls `wall` thick, `size` outside, centred on x and
/// y and standing on z = 0 (five boxes, a thin-walled test shape).
Mesh MakeTray(const Eigen::Vector3f& size, float wall, const Eigen::Vector4f& base_color = Eigen::Vector4f::Ones());

}  // namespace sar
