// Meshing the fused surface: Poisson with the base closed, small holes, open edges (scanner.h).
#include <pcl/point_types.h>
#include <pcl/surface/poisson.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>

#include "sar/core/error.h"
#include "sar/recon/scanner.h"

namespace sar::recon {

size_t OpenEdges(const MeshPrimitive& mesh) {
  // By vertex index: a surface that passes exactly through a grid corner can give two vertices at
  // one position on different sheets, which welding would join.
  std::map<std::pair<uint32_t, uint32_t>, int> count;
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      uint32_t a = mesh.indices[t + e], b = mesh.indices[t + (e + 1) % 3];
      if (a > b) std::swap(a, b);
      ++count[{a, b}];
    }
  }
  size_t open = 0;
  for (const auto& [e, c] : count) open += c != 2;
  return open;
}

int CloseSmallHoles(MeshPrimitive* mesh, int max_edges) {
  // Boundary edges (used by one face) in the direction that face runs them; a hole's loop runs
  // the other way, and a fan over it closes it.
  std::map<std::pair<uint32_t, uint32_t>, int> count;
  auto& ix = mesh->indices;
  for (size_t t = 0; t + 2 < ix.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      uint32_t a = ix[t + e], b = ix[t + (e + 1) % 3];
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  }
  std::map<uint32_t, uint32_t> next;  // hole loop: b -> a for a face edge a -> b on the boundary
  bool ambiguous = false;
  for (size_t t = 0; t + 2 < ix.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = ix[t + e], b = ix[t + (e + 1) % 3];
      if (count[{std::min(a, b), std::max(a, b)}] != 1) continue;
      ambiguous |= !next.emplace(b, a).second;
    }
  }
  if (ambiguous) return 0;  // a vertex on two holes: leave it to the caller's check
  int closed = 0;
  std::map<uint32_t, bool> done;
  for (const auto& [start, unused] : next) {
    if (done[start]) continue;
    std::vector<uint32_t> loop = {start};
    uint32_t v = next[start];
    while (v != start && static_cast<int>(loop.size()) <= max_edges && next.count(v)) loop.push_back(v), v = next[v];
    for (uint32_t u : loop) done[u] = true;
    if (v != start || static_cast<int>(loop.size()) > max_edges || loop.size() < 3) continue;
    for (size_t k = 1; k + 1 < loop.size(); ++k) ix.insert(ix.end(), {loop[0], loop[k], loop[k + 1]});
    ++closed;
  }
  return closed;
}

SurfacePoints WithBase(const SurfacePoints& s, float base_z) {
  SurfacePoints out = s;
  {
    // The footprint: the part's shadow on the bench from above (cells of 2 mm), gaps closed,
    // holes filled; a point with a downward normal in each cell.
    const float cell = 0.002f;
    Eigen::Vector2f lo(1e9f, 1e9f), hi(-1e9f, -1e9f);
    for (const auto& p : s.points) lo = lo.cwiseMin(p.head<2>()), hi = hi.cwiseMax(p.head<2>());
    const int pad = 3;
    const int w = static_cast<int>((hi.x() - lo.x()) / cell) + 1 + 2 * pad,
              h = static_cast<int>((hi.y() - lo.y()) / cell) + 1 + 2 * pad;
    if (static_cast<int64_t>(w) * h < 4'000'000) {
      std::vector<uint8_t> occ(static_cast<size_t>(w) * h, 0);
      for (const auto& p : s.points) {
        const int x = static_cast<int>((p.x() - lo.x()) / cell) + pad,
                  y = static_cast<int>((p.y() - lo.y()) / cell) + pad;
        occ[static_cast<size_t>(y) * w + x] = 1;
      }
      auto morph = [&](bool dilate) {
        std::vector<uint8_t> next(occ.size(), 0);
        for (int y = 1; y + 1 < h; ++y) {
          for (int x = 1; x + 1 < w; ++x) {
            bool any = false, all = true;
            for (int dy = -1; dy <= 1; ++dy) {
              for (int dx = -1; dx <= 1; ++dx) {
                const bool v = occ[static_cast<size_t>(y + dy) * w + x + dx] != 0;
                any |= v, all &= v;
              }
            }
            next[static_cast<size_t>(y) * w + x] = dilate ? any : all;
          }
        }
        occ.swap(next);
      };
      morph(true), morph(true), morph(false), morph(false);
      // Holes: cells not reached from the border.
      std::vector<uint8_t> outside(occ.size(), 0);
      std::vector<int> stack = {0};
      outside[0] = 1;
      while (!stack.empty()) {
        const int c = stack.back();
        stack.pop_back();
        const int x = c % w, y = c / w;
        const int nb[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
        for (const auto& q : nb) {
          if (q[0] < 0 || q[1] < 0 || q[0] >= w || q[1] >= h) continue;
          const int k = q[1] * w + q[0];
          if (outside[k] || occ[k]) continue;
          outside[k] = 1;
          stack.push_back(k);
        }
      }
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          if (outside[static_cast<size_t>(y) * w + x]) continue;
          out.points.emplace_back(lo.x() + (x - pad + 0.5f) * cell, lo.y() + (y - pad + 0.5f) * cell, base_z);
          out.normals.emplace_back(0.0f, 0.0f, -1.0f);
        }
      }
    }
  }
  return out;
}

MeshPrimitive PoissonMesh(const SurfacePoints& surface, int depth, std::optional<float> base_z) {
  if (surface.points.size() < 100) {
    throw InputError({"", 0, 0, "scan surface"},
                     "too few surface points to mesh (" + std::to_string(surface.points.size()) + ")");
  }
  const SurfacePoints s = base_z ? WithBase(surface, *base_z) : surface;
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud(new pcl::PointCloud<pcl::PointNormal>);
  for (size_t i = 0; i < s.points.size(); ++i) {
    pcl::PointNormal p;
    p.x = s.points[i].x(), p.y = s.points[i].y(), p.z = s.points[i].z();
    p.normal_x = s.normals[i].x(), p.normal_y = s.normals[i].y(), p.normal_z = s.normals[i].z();
    cloud->push_back(p);
  }
  pcl::Poisson<pcl::PointNormal> poisson;
  poisson.setDepth(depth);
  poisson.setInputCloud(cloud);
  poisson.setThreads(2);
  poisson.setOutputPolygons(false);
  poisson.setManifold(true);
  pcl::PointCloud<pcl::PointNormal> verts;
  std::vector<pcl::Vertices> polys;
  poisson.reconstruct(verts, polys);
  MeshPrimitive m;
  for (const auto& v : verts.points) m.positions.emplace_back(v.x, v.y, v.z);
  for (const auto& p : polys) {
    for (size_t k = 1; k + 1 < p.vertices.size(); ++k) {  // a fan, should a polygon come out
      for (const size_t c : {size_t{0}, k, k + 1}) m.indices.push_back(static_cast<uint32_t>(p.vertices[c]));
    }
  }
  if (m.indices.empty()) throw InputError({"", 0, 0, "scan surface"}, "the Poisson reconstruction gave no surface");
  CloseSmallHoles(&m, 12);  // the iso-surface extraction leaves the odd triangle out
  // Outward winding (positive volume), then area-weighted vertex normals.
  double volume = 0;
  for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    volume += m.positions[m.indices[t]].cast<double>().dot(
        m.positions[m.indices[t + 1]].cast<double>().cross(m.positions[m.indices[t + 2]].cast<double>()));
  }
  if (volume < 0) {
    for (size_t t = 0; t + 2 < m.indices.size(); t += 3) std::swap(m.indices[t + 1], m.indices[t + 2]);
  }
  ComputeVertexNormals(m);
  return m;
}

}  // namespace sar::recon
