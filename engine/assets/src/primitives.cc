#include "sar/assets/primitives.h"

#include <cmath>

namespace sar {
namespace {
void AddQuad(MeshPrimitive& p, const Eigen::Vector3f& c, const Eigen::Vector3f& u, const Eigen::Vector3f& v) {
  const Eigen::Vector3f n = u.cross(v).normalized();
  const uint32_t b = static_cast<uint32_t>(p.positions.size());
  for (auto [a, bb] : {std::pair{-1.f, -1.f}, {1.f, -1.f}, {1.f, 1.f}, {-1.f, 1.f}}) {
    p.positions.push_back(c + a * u + bb * v);
    p.normals.push_back(n);
    p.uvs.emplace_back(0.5f * (a + 1), 0.5f * (1 - bb));
  }
  p.indices.insert(p.indices.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
}
}  // namespace

MeshPrimitive MakeBox(const Eigen::Vector3f& size) {
  MeshPrimitive p;
  const Eigen::Vector3f h = size / 2;
  const Eigen::Vector3f x(h.x(), 0, 0), y(0, h.y(), 0), z(0, 0, h.z());
  AddQuad(p, x, y, z);
  AddQuad(p, -x, z, y);
  AddQuad(p, y, z, x);
  AddQuad(p, -y, x, z);
  AddQuad(p, z, x, y);
  AddQuad(p, -z, y, x);
  return p;
}

MeshPrimitive MakeQuad(float sx, float sy) {
  MeshPrimitive p;
  AddQuad(p, Eigen::Vector3f::Zero(), Eigen::Vector3f(sx / 2, 0, 0), Eigen::Vector3f(0, sy / 2, 0));
  return p;
}

MeshPrimitive MakeCylinder(float r, float height, int segments) {
  MeshPrimitive p;
  const float hz = height / 2;
  auto ring = [&](float z, bool cap, float nz) {
    const uint32_t base = static_cast<uint32_t>(p.positions.size());
    for (int i = 0; i < segments; ++i) {
      const float a = 2.0f * static_cast<float>(M_PI) * i / segments;
      p.positions.emplace_back(r * std::cos(a), r * std::sin(a), z);
      p.normals.push_back(cap ? Eigen::Vector3f(0, 0, nz) : Eigen::Vector3f(std::cos(a), std::sin(a), 0));
      p.uvs.emplace_back(static_cast<float>(i) / segments, z > 0 ? 0.0f : 1.0f);
    }
    return base;
  };
  const uint32_t s = static_cast<uint32_t>(segments);
  const uint32_t bottom = ring(-hz, false, 0), top = ring(hz, false, 0);
  for (uint32_t i = 0; i < s; ++i) {
    const uint32_t j = (i + 1) % s;
    p.indices.insert(p.indices.end(), {bottom + i, bottom + j, top + j, bottom + i, top + j, top + i});
  }
  for (float nz : {-1.0f, 1.0f}) {
    const uint32_t cap = ring(nz * hz, true, nz);
    const uint32_t centre = static_cast<uint32_t>(p.positions.size());
    p.positions.emplace_back(0, 0, nz * hz);
    p.normals.emplace_back(0, 0, nz);
    p.uvs.emplace_back(0.5f, 0.5f);
    for (uint32_t i = 0; i < s; ++i) {
      const uint32_t j = (i + 1) % s;
      if (nz > 0)
        p.indices.insert(p.indices.end(), {centre, cap + i, cap + j});
      else
        p.indices.insert(p.indices.end(), {centre, cap + j, cap + i});
    }
  }
  return p;
}

MeshPrimitive MakeUvSphere(float radius, int rings, int segments) {
  MeshPrimitive p;
  for (int r = 0; r <= rings; ++r) {
    const float theta = static_cast<float>(M_PI) * r / rings;
    for (int s = 0; s <= segments; ++s) {
      const float phi = 2.0f * static_cast<float>(M_PI) * s / segments;
      const Eigen::Vector3f n(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      p.positions.push_back(radius * n);
      p.normals.push_back(n);
      p.uvs.emplace_back(static_cast<float>(s) / segments, static_cast<float>(r) / rings);
    }
  }
  const uint32_t row = static_cast<uint32_t>(segments + 1);
  for (uint32_t r = 0; r < static_cast<uint32_t>(rings); ++r) {
    for (uint32_t s = 0; s < static_cast<uint32_t>(segments); ++s) {
      const uint32_t a = r * row + s, b = a + row;
      if (r != 0) p.indices.insert(p.indices.end(), {a, b, a + 1});
      if (r + 1 != static_cast<uint32_t>(rings)) p.indices.insert(p.indices.end(), {a + 1, b, b + 1});
    }
  }
  return p;
}

MeshPrimitive Transformed(MeshPrimitive p, const Eigen::Affine3f& t) {
  const Eigen::Matrix3f n = t.linear().inverse().transpose();
  for (auto& v : p.positions) v = t * v;
  for (auto& v : p.normals) v = (n * v).normalized();
  return p;
}

MeshPrimitive Colored(MeshPrimitive p, const Eigen::Vector4f& rgba) {
  p.colors.assign(p.positions.size(), rgba);
  return p;
}

Mesh MakeMesh(std::vector<MeshPrimitive> primitives, const Eigen::Vector4f& base_color, const std::string& name) {
  Mesh m;
  m.source = "(made in code)";
  m.materials.push_back({name, base_color, -1});
  for (auto& p : primitives) {
    p.material = 0;
    m.primitives.push_back(std::move(p));
  }
  return m;
}

Mesh MakeTray(const Eigen::Vector3f& size, float wall, const Eigen::Vector4f& base_color) {
  const float t = wall, x = size.x(), y = size.y(), z = size.z();
  auto box = [](const Eigen::Vector3f& extent, const Eigen::Vector3f& at) {
    return Transformed(MakeBox(extent), Eigen::Affine3f(Eigen::Translation3f(at)));
  };
  return MakeMesh({box({x, y, t}, {0, 0, t / 2}),
                   box({x, t, z - t}, {0, (y - t) / 2, t + (z - t) / 2}),
                   box({x, t, z - t}, {0, -(y - t) / 2, t + (z - t) / 2}),
                   box({t, y - 2 * t, z - t}, {(x - t) / 2, 0, t + (z - t) / 2}),
                   box({t, y - 2 * t, z - t}, {-(x - t) / 2, 0, t + (z - t) / 2})},
                  base_color);
}

}  // namespace sar
