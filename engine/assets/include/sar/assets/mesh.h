#pragma once
// Triangle meshes on the CPU, as loaded from files. Node transforms are applied at load time, so
// a Mesh is a flat list of primitives in the mesh's own frame ("object"). Units: glTF is metres
// by its specification, STEP and IGES say theirs and load in metres; OBJ, PLY, STL, DAE and FBX
// carry no reliable unit and are taken as they are (a scene gives a scale for millimetre files).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "sar/assets/image.h"

namespace sar {

struct MeshPrimitive {
  std::vector<Eigen::Vector3f> positions;  ///< object frame, file units (metres for glTF)
  std::vector<Eigen::Vector3f> normals;    ///< unit length; same count as positions
  std::vector<Eigen::Vector4f> colors;     ///< RGBA 0..1 per vertex; empty: white
  std::vector<Eigen::Vector2f> uvs;        ///< texture coordinates (origin top-left); may be empty
  std::vector<uint32_t> indices;           ///< triangle list
  int material = -1;                       ///< index into Mesh::materials, -1: none
};

struct MeshMaterial {
  std::string name;
  Eigen::Vector4f base_color = Eigen::Vector4f::Ones();  ///< RGBA 0..1
  int texture = -1;                                      ///< index into Mesh::textures, -1: none
};

struct Mesh {
  std::string source;  ///< the file it came from
  std::vector<MeshPrimitive> primitives;
  std::vector<MeshMaterial> materials;
  std::vector<Image> textures;
  std::vector<std::string> warnings;  ///< things skipped while loading (e.g. a missing texture)

  size_t VertexCount() const;
  size_t TriangleCount() const;
  Eigen::AlignedBox3f Bounds() const;
};

/// Loads .gltf/.glb (tinygltf), .step/.stp/.iges/.igs (Open CASCADE, sar/assets/cad.h: every
/// part in the assembly's frame, metres, tessellated at 0.1 mm) or .obj .ply .stl .dae .fbx and
/// the other formats assimp reads. Throws InputError naming the file for a missing, truncated or
/// corrupt file, or one without triangles. Never crashes on bad input that the parsers reject.
Mesh LoadMesh(const std::string& path);
/// Whether the file's format fixes its unit, so its mesh loads in metres (glTF, STEP, IGES);
/// other formats' numbers are in whatever unit the tool that wrote them used.
bool MeshFileHasUnit(const std::string& path);

/// Writes a binary glTF 2.0 (.glb) with positions, normals, vertex colours, texture coordinates,
/// materials and their textures (embedded PNG).
void SaveGlb(const std::string& path, const Mesh& mesh);

/// Writes a binary PLY with positions, normals, vertex colours (RGBA, 8 bits) and triangles.
void SavePly(const std::string& path, const Mesh& mesh);
/// Flat-shaded normals (one per vertex, from the triangle each vertex belongs to) where a
/// primitive has none; checks indices and finiteness. Throws InputError naming `source`.
void FinishPrimitive(MeshPrimitive& primitive, const std::string& source);
/// Area-weighted vertex normals over the triangles that share each vertex (+z where none).
void ComputeVertexNormals(MeshPrimitive& primitive);

/// Line segments (pairs of points) along feature edges: boundary edges, non-manifold edges and
/// edges whose two faces meet at more than `crease_deg`. Vertices are welded by position first,
/// so flat-shaded meshes (split vertices) give their true edges.
std::vector<Eigen::Vector3f> FeatureEdges(const Mesh& mesh, float crease_deg = 30.0f);

}  // namespace sar
