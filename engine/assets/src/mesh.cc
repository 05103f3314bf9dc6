#include "sar/assets/mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <unordered_map>

#include "mesh_loaders.h"
#include "sar/assets/cad.h"
#include "sar/core/error.h"

namespace sar {

size_t Mesh::VertexCount() const {
  size_t n = 0;
  for (const auto& p : primitives) n += p.positions.size();
  return n;
}

size_t Mesh::TriangleCount() const {
  size_t n = 0;
  for (const auto& p : primitives) n += p.indices.size() / 3;
  return n;
}

Eigen::AlignedBox3f Mesh::Bounds() const {
  Eigen::AlignedBox3f box;
  for (const auto& p : primitives)
    for (const auto& v : p.positions) box.extend(v);
  return box;
}

void ComputeVertexNormals(MeshPrimitive& p) {
  p.normals.assign(p.positions.size(), Eigen::Vector3f::Zero());
  for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
    const uint32_t a = p.indices[t], b = p.indices[t + 1], c = p.indices[t + 2];
    const Eigen::Vector3f n = (p.positions[b] - p.positions[a]).cross(p.positions[c] - p.positions[a]);
    p.normals[a] += n;
    p.normals[b] += n;
    p.normals[c] += n;
  }
  for (auto& n : p.normals) {
    const float len = n.norm();
    n = len > 1e-20f ? Eigen::Vector3f(n / len) : Eigen::Vector3f::UnitZ();
  }
}

void FinishPrimitive(MeshPrimitive& p, const std::string& source) {
  if (p.indices.size() % 3 != 0) throw InputError({source, 0, 0, ""}, "index count is not a multiple of 3");
  for (uint32_t i : p.indices) {
    if (i >= p.positions.size()) {
      throw InputError({source, 0, 0, ""},
                       "triangle index " + std::to_string(i) + " is out of range (" +
                           std::to_string(p.positions.size()) + " vertices)");
    }
  }
  for (const auto& v : p.positions) {
    if (!v.allFinite()) throw InputError({source, 0, 0, ""}, "vertex position is not finite (NaN or infinity)");
  }
  if (!p.colors.empty() && p.colors.size() != p.positions.size()) p.colors.clear();
  if (!p.uvs.empty() && p.uvs.size() != p.positions.size()) p.uvs.clear();
  bool normals_ok = p.normals.size() == p.positions.size();
  for (size_t i = 0; normals_ok && i < p.normals.size(); ++i) normals_ok = p.normals[i].allFinite();
  if (normals_ok) {
    for (auto& n : p.normals) {
      const float len = n.norm();
      n = len > 1e-12f ? Eigen::Vector3f(n / len) : Eigen::Vector3f::UnitZ();
    }
    return;
  }
  ComputeVertexNormals(p);
}

std::vector<Eigen::Vector3f> FeatureEdges(const Mesh& mesh, float crease_deg) {
  // Weld by position on a grid of 1e-6 of the model's size.
  const Eigen::AlignedBox3f box = mesh.Bounds();
  const float cell = std::max(box.diagonal().norm(), 1e-6f) * 1e-6f;
  std::map<std::array<int64_t, 3>, uint32_t> ids;
  std::vector<Eigen::Vector3f> welded;
  auto id_of = [&](const Eigen::Vector3f& v) {
    const std::array<int64_t, 3> key{
        std::llround(v.x() / cell), std::llround(v.y() / cell), std::llround(v.z() / cell)};
    auto [it, inserted] = ids.try_emplace(key, static_cast<uint32_t>(welded.size()));
    if (inserted) welded.push_back(v);
    return it->second;
  };
  struct EdgeFaces {
    std::vector<Eigen::Vector3f> normals;
  };
  std::unordered_map<uint64_t, EdgeFaces> edges;
  for (const auto& p : mesh.primitives) {
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      const uint32_t v[3] = {
          id_of(p.positions[p.indices[t]]), id_of(p.positions[p.indices[t + 1]]), id_of(p.positions[p.indices[t + 2]])};
      if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;  // degenerate
      const Eigen::Vector3f n = (welded[v[1]] - welded[v[0]]).cross(welded[v[2]] - welded[v[0]]).normalized();
      for (int e = 0; e < 3; ++e) {
        const uint32_t a = std::min(v[e], v[(e + 1) % 3]), b = std::max(v[e], v[(e + 1) % 3]);
        edges[(static_cast<uint64_t>(a) << 32) | b].normals.push_back(n);
      }
    }
  }
  const float cos_crease = std::cos(crease_deg * static_cast<float>(M_PI) / 180.0f);
  std::vector<Eigen::Vector3f> lines;
  for (const auto& [key, faces] : edges) {
    const bool feature = faces.normals.size() != 2 || faces.normals[0].dot(faces.normals[1]) < cos_crease;
    if (!feature) continue;
    lines.push_back(welded[key >> 32]);
    lines.push_back(welded[key & 0xffffffffu]);
  }
  return lines;
}

bool MeshFileHasUnit(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".gltf" || ext == ".glb" || IsCadFile(path);
}

Mesh LoadMesh(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError({path, 0, 0, ""}, "mesh file not found");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (IsCadFile(path)) return LoadCad(path).Flatten();  // metres, primitives finished there
  Mesh mesh = (ext == ".gltf" || ext == ".glb") ? internal::LoadGltf(path)
              : ext == ".ply"                   ? internal::LoadPly(path)
                                                : internal::LoadWithAssimp(path);
  mesh.source = path;
  for (auto& p : mesh.primitives) FinishPrimitive(p, path);
  mesh.primitives.erase(
      std::remove_if(
          mesh.primitives.begin(), mesh.primitives.end(), [](const MeshPrimitive& p) { return p.indices.empty(); }),
      mesh.primitives.end());
  if (mesh.primitives.empty()) throw InputError({path, 0, 0, ""}, "the file holds no triangles");
  return mesh;
}

}  // namespace sar
