#include "sar/recon/outline.h"

#include <pcl/features/principal_curvatures.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <unordered_map>

#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar::recon {

const OptionTable<OutlineOptions>& OutlineOptions::Table() {
  using O = OutlineOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("radius_m", &O::radius_m, Range::Above(0))
                                          .Add("threshold", &O::threshold, Range::Above(0))
                                          .Add("max_edge_m", &O::max_edge_m, Range::Above(0));
  return table;
}
bool OutlineOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void OutlineOptions::Check() const { Table().Check(*this); }

namespace {

// Position -> welded index, at 1 um.
struct Welder {
  std::map<std::array<int64_t, 3>, uint32_t> index;
  std::vector<Eigen::Vector3f> positions;
  uint32_t Add(const Eigen::Vector3f& p) {
    const std::array<int64_t, 3> key = {
        std::llround(p.x() * 1e6), std::llround(p.y() * 1e6), std::llround(p.z() * 1e6)};
    auto [it, inserted] = index.try_emplace(key, static_cast<uint32_t>(positions.size()));
    if (inserted) positions.push_back(p);
    return it->second;
  }
};

}  // namespace

MeshPrimitive WeldAndSubdivide(const Mesh& mesh, double max_edge_m) {
  Welder w;
  std::vector<uint32_t> tris;
  for (const MeshPrimitive& p : mesh.primitives) {
    for (size_t i = 0; i + 2 < p.indices.size(); i += 3) {
      const uint32_t a = w.Add(p.positions[p.indices[i]]), b = w.Add(p.positions[p.indices[i + 1]]),
                     c = w.Add(p.positions[p.indices[i + 2]]);
      if (a != b && b != c && a != c) tris.insert(tris.end(), {a, b, c});
    }
  }
  if (tris.empty()) throw InputError({mesh.source, 0, 0, ""}, "the mesh has no faces");
  std::vector<Eigen::Vector3f>& pos = w.positions;
  // Split every edge longer than max_edge at its midpoint (shared between the two faces), 1 to 4
  // on faces with three long edges, repeatedly; faces with one or two long edges are split into
  // 2 or 3 so no T-junctions remain.
  const float max2 = static_cast<float>(max_edge_m * max_edge_m);
  for (int round = 0; round < 16; ++round) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto midpoint = [&](uint32_t a, uint32_t b) -> int64_t {
      if ((pos[a] - pos[b]).squaredNorm() <= max2) return -1;
      const auto key = std::minmax(a, b);
      auto [it, inserted] = mid.try_emplace({key.first, key.second}, static_cast<uint32_t>(pos.size()));
      if (inserted) pos.push_back(0.5f * (pos[a] + pos[b]));
      return it->second;
    };
    std::vector<uint32_t> out;
    bool split = false;
    for (size_t i = 0; i < tris.size(); i += 3) {
      const uint32_t v[3] = {tris[i], tris[i + 1], tris[i + 2]};
      const int64_t m[3] = {midpoint(v[0], v[1]), midpoint(v[1], v[2]), midpoint(v[2], v[0])};
      const int n = (m[0] >= 0) + (m[1] >= 0) + (m[2] >= 0);
      if (n == 0) {
        out.insert(out.end(), v, v + 3);
        continue;
      }
      split = true;
      if (n == 3) {
        const uint32_t a = static_cast<uint32_t>(m[0]), b = static_cast<uint32_t>(m[1]),
                       c = static_cast<uint32_t>(m[2]);
        out.insert(out.end(), {v[0], a, c, a, v[1], b, c, b, v[2], a, b, c});
        continue;
      }
      // One or two long edges: fan from the first split edge's midpoint.
      int k = 0;
      while (m[k] < 0) ++k;
      const uint32_t mk = static_cast<uint32_t>(m[k]);
      const uint32_t a = v[k], b = v[(k + 1) % 3], c = v[(k + 2) % 3];
      const int64_t m_bc = m[(k + 1) % 3], m_ca = m[(k + 2) % 3];
      if (m_bc >= 0) {
        out.insert(out.end(), {a, mk, c, mk, b, static_cast<uint32_t>(m_bc), mk, static_cast<uint32_t>(m_bc), c});
      } else if (m_ca >= 0) {
        out.insert(out.end(), {mk, b, c, a, mk, static_cast<uint32_t>(m_ca), mk, c, static_cast<uint32_t>(m_ca)});
      } else {
        out.insert(out.end(), {a, mk, c, mk, b, c});
      }
    }
    tris.swap(out);
    if (!split) break;
  }
  MeshPrimitive prim;
  prim.positions = pos;
  prim.indices = tris;
  ComputeVertexNormals(prim);
  return prim;
}

CurvatureMesh ComputeOutline(const Mesh& mesh, const OutlineOptions& o) {
  o.Check();
  CurvatureMesh out;
  out.mesh = WeldAndSubdivide(mesh, o.max_edge_m);
  const auto& pos = out.mesh.positions;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  for (size_t i = 0; i < pos.size(); ++i) {
    cloud->push_back({pos[i].x(), pos[i].y(), pos[i].z()});
    const Eigen::Vector3f& n = out.mesh.normals[i];
    normals->push_back(pcl::Normal(n.x(), n.y(), n.z()));
  }
  // Principal curvatures: PCA of the neighbours' normals projected on the tangent plane.
  pcl::PrincipalCurvaturesEstimation<pcl::PointXYZ, pcl::Normal, pcl::PrincipalCurvatures> pce;
  pce.setInputCloud(cloud);
  pce.setInputNormals(normals);
  pce.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  pce.setRadiusSearch(o.radius_m);
  pcl::PointCloud<pcl::PrincipalCurvatures> pcs;
  pce.compute(pcs);
  const size_t n = pos.size();
  out.k1.resize(n), out.k2.resize(n), out.mean.resize(n), out.edge.resize(n);
  out.mesh.colors.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const float a = std::isfinite(pcs[i].pc1) ? pcs[i].pc1 : 0.0f, b = std::isfinite(pcs[i].pc2) ? pcs[i].pc2 : 0.0f;
    out.k1[i] = std::max(a, b), out.k2[i] = std::min(a, b), out.mean[i] = 0.5f * (a + b);
    out.edge[i] = out.k1[i] > o.threshold;
    out.mesh.colors[i] = out.edge[i] ? o.edge_color : o.face_color;
  }
  return out;
}

void SampleSurface(const Mesh& mesh,
                   double spacing,
                   std::vector<Eigen::Vector3f>* points,
                   std::vector<Eigen::Vector3f>* normals,
                   uint64_t seed) {
  std::vector<std::array<Eigen::Vector3f, 3>> tris;
  std::vector<double> area;
  for (const MeshPrimitive& p : mesh.primitives) {
    for (size_t i = 0; i + 2 < p.indices.size(); i += 3) {
      tris.push_back({p.positions[p.indices[i]], p.positions[p.indices[i + 1]], p.positions[p.indices[i + 2]]});
      area.push_back(0.5 * (tris.back()[1] - tris.back()[0]).cross(tris.back()[2] - tris.back()[0]).norm());
    }
  }
  const double total = std::accumulate(area.begin(), area.end(), 0.0);
  if (tris.empty() || !(total > 0)) throw InputError({mesh.source, 0, 0, ""}, "the mesh has no faces");
  const size_t n = static_cast<size_t>(std::ceil(total / (spacing * spacing)));
  std::mt19937_64 rng(seed);
  std::discrete_distribution<size_t> pick(area.begin(), area.end());
  std::uniform_real_distribution<float> u(0, 1);
  points->clear(), normals->clear();
  for (size_t k = 0; k < n; ++k) {
    const auto& t = tris[pick(rng)];
    const float r1 = std::sqrt(u(rng)), r2 = u(rng);
    points->push_back((1 - r1) * t[0] + r1 * (1 - r2) * t[1] + r1 * r2 * t[2]);
    normals->push_back((t[1] - t[0]).cross(t[2] - t[0]).normalized());
  }
}

std::vector<double> DistancesToMesh(const std::vector<Eigen::Vector3f>& points, const Mesh& mesh, double spacing) {
  std::vector<Eigen::Vector3f> sp, sn;
  SampleSurface(mesh, spacing, &sp, &sn);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<size_t> kept;  // samples of finite faces (a NaN vertex is the mesh's defect, not a place)
  for (size_t i = 0; i < sp.size(); ++i) {
    if (sp[i].allFinite() && sn[i].allFinite()) cloud->push_back({sp[i].x(), sp[i].y(), sp[i].z()}), kept.push_back(i);
  }
  std::vector<double> out(points.size(), std::numeric_limits<double>::infinity());
  if (kept.empty()) return out;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(cloud);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    if (!p.allFinite()) continue;  // infinitely far: it counts against the mesh
    tree.nearestKSearch(pcl::PointXYZ(p.x(), p.y(), p.z()), 1, idx, d2);
    const double d = std::sqrt(d2[0]);
    const size_t j = kept[static_cast<size_t>(idx[0])];
    out[i] = d <= spacing ? std::abs(sn[j].dot(p - sp[j])) : d;
  }
  return out;
}

Mesh ToTexturedMesh(const CurvatureMesh& outline, const OutlineOptions& o, const std::string& name) {
  Mesh m;
  m.source = name;
  MeshPrimitive p = outline.mesh;
  p.colors.clear();
  p.uvs.resize(p.positions.size());
  const int width = 64;
  for (size_t i = 0; i < p.positions.size(); ++i) {
    // From the first texel's centre to the last's: no sample reaches across the border (where a
    // repeating sampler would blend in the other end of the ramp).
    const float t = std::clamp(static_cast<float>(outline.k1[i] / (2 * o.threshold)), 0.0f, 1.0f);
    p.uvs[i] = Eigen::Vector2f((0.5f + (width - 1) * t) / width, 0.5f);
  }
  Image ramp(width, 4);
  for (int y = 0; y < ramp.height; ++y) {
    for (int x = 0; x < ramp.width; ++x) {
      const Eigen::Vector4f& c = x < ramp.width / 2 ? o.face_color : o.edge_color;
      for (int k = 0; k < 4; ++k)
        ramp.at(x, y)[k] = static_cast<uint8_t>(std::lround(255 * std::clamp(c[k], 0.0f, 1.0f)));
    }
  }
  m.textures.push_back(std::move(ramp));
  MeshMaterial mat;
  mat.name = "curvature ramp";
  mat.texture = 0;
  m.materials.push_back(mat);
  p.material = 0;
  m.primitives.push_back(std::move(p));
  return m;
}

Mesh ToMesh(const CurvatureMesh& outline, const std::string& name) {
  Mesh m;
  m.source = name;
  m.primitives.push_back(outline.mesh);
  return m;
}

}  // namespace sar::recon
