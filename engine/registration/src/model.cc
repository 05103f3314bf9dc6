#include <pcl/features/fpfh_omp.h>
#include <pcl/keypoints/iss_3d.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include "internal.h"
#include "sar/core/error.h"
#include "sar/core/hash.h"
#include "sar/core/options.h"
#include "sar/core/paths.h"

namespace sar::registration {

const OptionTable<ModelOptions>& ModelOptions::Table() {
  using O = ModelOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("points", &O::points, Range::Between(100, 200000))
                                          .Add("keypoint_voxel_m", &O::keypoint_voxel_m, Range::Above(0))
                                          .Add("iss_keypoints", &O::iss_keypoints)
                                          .Add("feature_radius_m", &O::feature_radius_m, Range::Above(0))
                                          .Add("grid_voxel_m", &O::grid_voxel_m, Range::Above(0))
                                          .Add("grid_margin_m", &O::grid_margin_m, Range::Above(0))
                                          .Add("visible_only", &O::visible_only)
                                          .Rule([](const O& o) -> std::string {
                                            if (o.up_in_model.allFinite() && o.up_in_model.norm() > 1e-6) return "";
                                            return "up_in_model must be a direction, not zero";
                                          });
  return table;
}
bool ModelOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void ModelOptions::Check() const { Table().Check(*this); }

std::vector<int> VoxelSubsample(const std::vector<Eigen::Vector3f>& points, double voxel) {
  struct Cell {
    int index = -1;
    float d2 = 1e30f;
  };
  std::unordered_map<int64_t, Cell> cells;
  cells.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f g = points[i] / static_cast<float>(voxel);
    const Eigen::Vector3f f(std::floor(g.x()), std::floor(g.y()), std::floor(g.z()));
    const int64_t key = ((static_cast<int64_t>(f.x()) + (1 << 20)) << 42) ^
                        ((static_cast<int64_t>(f.y()) + (1 << 20)) << 21) ^ (static_cast<int64_t>(f.z()) + (1 << 20));
    const float d2 = (g - f - Eigen::Vector3f::Constant(0.5f)).squaredNorm();
    Cell& c = cells[key];
    if (d2 < c.d2) c = {static_cast<int>(i), d2};
  }
  std::vector<int> out;
  out.reserve(cells.size());
  for (const auto& [k, c] : cells) out.push_back(c.index);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<int> VoxelSubsampleIndices(const std::vector<Eigen::Vector3f>& points, double voxel_m) {
  return VoxelSubsample(points, voxel_m);
}

std::vector<int> Keypoints(const std::vector<Eigen::Vector3f>& points, double voxel, bool iss) {
  if (!iss) return VoxelSubsample(points, voxel);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : points) cloud->push_back({p.x(), p.y(), p.z()});
  pcl::ISSKeypoint3D<pcl::PointXYZ, pcl::PointXYZ> detector;
  detector.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  detector.setSalientRadius(2.5 * voxel);
  detector.setNonMaxRadius(voxel);
  detector.setThreshold21(0.975);
  detector.setThreshold32(0.975);
  detector.setMinNeighbors(5);
  detector.setNumberOfThreads(2);
  detector.setInputCloud(cloud);
  pcl::PointCloud<pcl::PointXYZ> keys;
  detector.compute(keys);
  const pcl::PointIndicesConstPtr idx = detector.getKeypointsIndices();
  std::vector<int> out(idx->indices.begin(), idx->indices.end());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<Feature> ComputeFpfh(const std::vector<Eigen::Vector3f>& points,
                                 const std::vector<Eigen::Vector3f>& normals,
                                 const std::vector<int>& at,
                                 double radius) {
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud(new pcl::PointCloud<pcl::PointNormal>);
  cloud->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    auto& p = (*cloud)[i];
    p.x = points[i].x(), p.y = points[i].y(), p.z = points[i].z();
    p.normal_x = normals[i].x(), p.normal_y = normals[i].y(), p.normal_z = normals[i].z();
  }
  pcl::PointCloud<pcl::PointNormal>::Ptr keys(new pcl::PointCloud<pcl::PointNormal>);
  for (int i : at) keys->push_back((*cloud)[i]);
  pcl::FPFHEstimationOMP<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> fpfh;
  fpfh.setNumberOfThreads(2);
  fpfh.setInputCloud(keys);
  fpfh.setSearchSurface(cloud);
  fpfh.setInputNormals(cloud);
  fpfh.setRadiusSearch(radius);
  pcl::PointCloud<pcl::FPFHSignature33> out;
  fpfh.compute(out);
  std::vector<Feature> features(out.size());
  for (size_t i = 0; i < out.size(); ++i) {
    std::copy(out[i].histogram, out[i].histogram + 33, features[i].begin());
    for (float& v : features[i]) {
      if (!std::isfinite(v)) v = 0;
    }
  }
  return features;
}

std::vector<Feature> ComputeFpfhOneSided(const std::vector<Eigen::Vector3f>& points,
                                         const std::vector<Eigen::Vector3f>& normals,
                                         const std::vector<int>& at,
                                         double radius) {
  // Each keypoint goes to the nearest of 26 directions (a cube's faces, edges and corners: none
  // is more than 35 degrees from it), and each direction's keypoints get their features over the
  // surface facing it (normals within 120 degrees): one FPFH run a direction, not one a keypoint.
  std::vector<Eigen::Vector3f> dirs;
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z)
        if (x || y || z) dirs.push_back(Eigen::Vector3f(x, y, z).normalized());
  std::vector<std::vector<size_t>> of_dir(dirs.size());  // positions in `at`
  for (size_t k = 0; k < at.size(); ++k) {
    const Eigen::Vector3f& n = normals[static_cast<size_t>(at[k])];
    size_t best = 0;
    for (size_t d = 1; d < dirs.size(); ++d)
      if (dirs[d].dot(n) > dirs[best].dot(n)) best = d;
    of_dir[best].push_back(k);
  }
  std::vector<Feature> out(at.size());
  std::vector<Eigen::Vector3f> p, n;
  std::vector<int> index(points.size());
  for (size_t d = 0; d < dirs.size(); ++d) {
    if (of_dir[d].empty()) continue;
    p.clear(), n.clear();
    for (size_t i = 0; i < points.size(); ++i) {
      index[i] = -1;
      if (normals[i].dot(dirs[d]) < -0.5f) continue;
      index[i] = static_cast<int>(p.size());
      p.push_back(points[i]), n.push_back(normals[i]);
    }
    std::vector<int> keys;
    for (size_t k : of_dir[d]) keys.push_back(index[static_cast<size_t>(at[k])]);
    const std::vector<Feature> f = ComputeFpfh(p, n, keys, radius);
    for (size_t j = 0; j < of_dir[d].size(); ++j) out[of_dir[d][j]] = f[j];
  }
  return out;
}

namespace {

uint64_t ContentKey(const Mesh& mesh, double scale, const ModelOptions& o) {
  Fnv1a h;
  for (const MeshPrimitive& p : mesh.primitives) {
    h.Add(p.positions.data(), p.positions.size() * sizeof(Eigen::Vector3f));
    h.Add(p.indices.data(), p.indices.size() * sizeof(uint32_t));
  }
  const double params[] = {scale,
                           static_cast<double>(o.points),
                           o.keypoint_voxel_m,
                           o.feature_radius_m,
                           o.grid_voxel_m,
                           o.grid_margin_m,
                           static_cast<double>(o.seed),
                           o.visible_only ? 1.0 : 0.0,
                           o.up_in_model.x(),
                           o.up_in_model.y(),
                           o.up_in_model.z(),
                           o.iss_keypoints ? 1.0 : 0.0,
                           5.0 /* format */};
  return h.Add(params, sizeof params).value();
}

template <class T>
void WriteVec(std::ostream& os, const std::vector<T>& v) {
  const uint64_t n = v.size();
  os.write(reinterpret_cast<const char*>(&n), sizeof n);
  os.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
}
template <class T>
bool ReadVec(std::istream& is, std::vector<T>* v) {
  uint64_t n = 0;
  if (!is.read(reinterpret_cast<char*>(&n), sizeof n) || n > (1ull << 28)) return false;
  v->resize(n);
  return static_cast<bool>(is.read(reinterpret_cast<char*>(v->data()), static_cast<std::streamsize>(n * sizeof(T))));
}

// Nearest-site propagation over the grid: cells holding a site start with it, then a forward and a
// backward sweep pass each cell's best site to its neighbours (exact up to rare ties at ~a voxel).
void FillGrid(Model::Impl& m, double margin) {
  Eigen::AlignedBox3f box(m.points.front(), m.points.front());
  for (const auto& p : m.points) box.extend(p);
  m.bounds = box;
  m.origin = box.min() - Eigen::Vector3f::Constant(static_cast<float>(margin));
  const Eigen::Vector3f size = box.sizes() + Eigen::Vector3f::Constant(static_cast<float>(2 * margin));
  m.dims = (size / m.voxel).array().ceil().cast<int>().max(1);
  const int nx = m.dims.x(), ny = m.dims.y(), nz = m.dims.z();
  m.grid.assign(static_cast<size_t>(nx) * ny * nz, -1);
  std::vector<float> d2(m.grid.size(), 1e30f);
  auto centre = [&](int x, int y, int z) -> Eigen::Vector3f {
    return m.origin + m.voxel * Eigen::Vector3f(x + 0.5f, y + 0.5f, z + 0.5f);
  };
  auto idx = [&](int x, int y, int z) { return (static_cast<size_t>(z) * ny + y) * nx + x; };
  for (size_t i = 0; i < m.points.size(); ++i) {
    const Eigen::Vector3i g = ((m.points[i] - m.origin) / m.voxel).cast<int>();
    const size_t c = idx(g.x(), g.y(), g.z());
    const float d = (centre(g.x(), g.y(), g.z()) - m.points[i]).squaredNorm();
    if (d < d2[c]) d2[c] = d, m.grid[c] = static_cast<int>(i);
  }
  const float reach2 = static_cast<float>(margin * margin);
  for (int pass = 0; pass < 2; ++pass) {
    const int s = pass == 0 ? 1 : -1;
    for (int zi = 0; zi < nz; ++zi) {
      const int z = pass == 0 ? zi : nz - 1 - zi;
      for (int yi = 0; yi < ny; ++yi) {
        const int y = pass == 0 ? yi : ny - 1 - yi;
        for (int xi = 0; xi < nx; ++xi) {
          const int x = pass == 0 ? xi : nx - 1 - xi;
          const size_t c = idx(x, y, z);
          const Eigen::Vector3f cc = centre(x, y, z);
          // The 13 neighbours already visited in this sweep direction.
          for (int dz = -1; dz <= 0; ++dz) {
            for (int dy = -1; dy <= 1; ++dy) {
              for (int dx = -1; dx <= 1; ++dx) {
                if (dz == 0 && (dy > 0 || (dy == 0 && dx >= 0))) continue;
                const int ax = x + s * dx, ay = y + s * dy, az = z + s * dz;
                if (ax < 0 || ay < 0 || az < 0 || ax >= nx || ay >= ny || az >= nz) continue;
                const int site = m.grid[idx(ax, ay, az)];
                if (site < 0) continue;
                const float d = (cc - m.points[site]).squaredNorm();
                if (d < d2[c]) d2[c] = d, m.grid[c] = site;
              }
            }
          }
        }
      }
    }
  }
  for (size_t c = 0; c < m.grid.size(); ++c) {
    if (d2[c] > reach2) m.grid[c] = -1;
  }
}

// Which samples can be seen from above: for each of a set of view directions (elevation >= 20
// degrees, as a sensor over the bench sees a part lying on it), the mesh is rasterised into an
// orthographic depth buffer at 1 mm; a sample is visible when nothing lies in front of it in at
// least one direction. Hidden surfaces (the face on the bench, the housing's top under a cover)
// would otherwise pull ICP towards surfaces the sensor never sees.
std::vector<bool> VisibleFromAbove(const std::vector<Eigen::Vector3f>& a,
                                   const std::vector<Eigen::Vector3f>& b,
                                   const std::vector<Eigen::Vector3f>& c,
                                   const std::vector<Eigen::Vector3f>& pts) {
  std::vector<bool> visible(pts.size(), false);
  const float res = 0.001f, tolerance = 0.0015f;
  for (double elev : {20.0, 45.0, 70.0, 90.0}) {
    const int azimuths = elev == 90.0 ? 1 : 8;
    for (int k = 0; k < azimuths; ++k) {
      const double e = elev * M_PI / 180, az = 2 * M_PI * k / azimuths;
      const Eigen::Vector3f d(static_cast<float>(std::cos(e) * std::cos(az)),
                              static_cast<float>(std::cos(e) * std::sin(az)),
                              static_cast<float>(std::sin(e)));  // towards the viewer
      Eigen::Vector3f u = d.unitOrthogonal(), v = d.cross(u);
      // Extent of the projection.
      float umin = 1e9f, umax = -1e9f, vmin = 1e9f, vmax = -1e9f;
      for (const auto& p : pts) {
        umin = std::min(umin, u.dot(p)), umax = std::max(umax, u.dot(p));
        vmin = std::min(vmin, v.dot(p)), vmax = std::max(vmax, v.dot(p));
      }
      const int w = static_cast<int>((umax - umin) / res) + 3, h = static_cast<int>((vmax - vmin) / res) + 3;
      if (static_cast<int64_t>(w) * h > 16'000'000) continue;  // a huge part: skip the test
      std::vector<float> depth(static_cast<size_t>(w) * h, -1e9f);
      auto to2 = [&](const Eigen::Vector3f& p) -> Eigen::Vector3f {
        return {(u.dot(p) - umin) / res + 1, (v.dot(p) - vmin) / res + 1, d.dot(p)};
      };
      for (size_t t = 0; t < a.size(); ++t) {
        const Eigen::Vector3f p0 = to2(a[t]), p1 = to2(b[t]), p2 = to2(c[t]);
        const float area = (p1.x() - p0.x()) * (p2.y() - p0.y()) - (p2.x() - p0.x()) * (p1.y() - p0.y());
        if (std::abs(area) < 1e-9f) continue;
        const int x0 = std::max(0, static_cast<int>(std::floor(std::min({p0.x(), p1.x(), p2.x()}))));
        const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({p0.x(), p1.x(), p2.x()}))));
        const int y0 = std::max(0, static_cast<int>(std::floor(std::min({p0.y(), p1.y(), p2.y()}))));
        const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({p0.y(), p1.y(), p2.y()}))));
        for (int y = y0; y <= y1; ++y) {
          for (int x = x0; x <= x1; ++x) {
            const float px = x + 0.5f, py = y + 0.5f;
            const float w0 = ((p1.x() - px) * (p2.y() - py) - (p2.x() - px) * (p1.y() - py)) / area;
            const float w1 = ((p2.x() - px) * (p0.y() - py) - (p0.x() - px) * (p2.y() - py)) / area;
            const float w2 = 1 - w0 - w1;
            if (w0 < 0 || w1 < 0 || w2 < 0) continue;
            float& dd = depth[static_cast<size_t>(y) * w + x];
            dd = std::max(dd, w0 * p0.z() + w1 * p1.z() + w2 * p2.z());
          }
        }
      }
      for (size_t i = 0; i < pts.size(); ++i) {
        if (visible[i]) continue;
        const Eigen::Vector3f q = to2(pts[i]);
        const int x = static_cast<int>(q.x()), y = static_cast<int>(q.y());
        float front = -1e9f;  // the nearest surface in a 3 x 3 neighbourhood (rasterisation gaps)
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = std::clamp(x + dx, 0, w - 1), ny = std::clamp(y + dy, 0, h - 1);
            front = std::max(front, depth[static_cast<size_t>(ny) * w + nx]);
          }
        }
        if (q.z() >= front - tolerance) visible[i] = true;
      }
    }
  }
  return visible;
}

}  // namespace

Model::Model() : impl_(std::make_unique<Impl>()) {}
Model::~Model() = default;
const std::vector<Eigen::Vector3f>& Model::points() const { return impl_->points; }
const std::vector<Eigen::Vector3f>& Model::normals() const { return impl_->normals; }
size_t Model::keypoint_count() const { return impl_->keypoints.size(); }
Eigen::AlignedBox3f Model::bounds() const { return impl_->bounds; }
bool Model::loaded_from_cache() const { return impl_->from_cache; }
int Model::Nearest(const Eigen::Vector3f& p) const { return impl_->Nearest(p); }

std::shared_ptr<Model> Model::Empty(const ModelOptions& o) {
  std::shared_ptr<Model> model(new Model());
  Impl& m = *model->impl_;
  m.voxel = static_cast<float>(o.grid_voxel_m);
  m.keypoint_voxel = o.keypoint_voxel_m;
  m.feature_radius = o.feature_radius_m;
  m.iss = o.iss_keypoints;
  return model;
}

std::shared_ptr<const Model> Model::FromPoints(std::vector<Eigen::Vector3f> points,
                                               std::vector<Eigen::Vector3f> normals,
                                               const ModelOptions& o,
                                               bool features) {
  o.Check();
  SAR_CHECK_MSG(points.size() == normals.size(), "points and normals differ in number");
  if (points.size() < 50)
    throw InputError({"", 0, 0, "model points"},
                     "too few surface points to register against (" + std::to_string(points.size()) + ")");
  std::shared_ptr<Model> model = Empty(o);
  Impl& m = *model->impl_;
  m.points = std::move(points);
  m.normals = std::move(normals);
  if (features) {
    m.keypoints = Keypoints(m.points, o.keypoint_voxel_m, o.iss_keypoints);
    m.features = ComputeFpfh(m.points, m.normals, m.keypoints, o.feature_radius_m);
  }
  FillGrid(m, o.grid_margin_m);
  return model;
}

std::shared_ptr<const Model> Model::Prepare(const Mesh& mesh,
                                            double scale,
                                            const ModelOptions& o,
                                            const std::string& cache_dir) {
  o.Check();
  std::shared_ptr<Model> model = Empty(o);
  Impl& m = *model->impl_;
  const uint64_t key = ContentKey(mesh, scale, o);
  std::ostringstream name;
  name << std::hex << key << ".partmodel";
  const std::string cache_path = cache_dir.empty() ? "" : cache_dir + "/" + name.str();
  if (!cache_path.empty() && std::filesystem::exists(cache_path)) {
    std::ifstream in(cache_path, std::ios::binary);
    bool ok =
        ReadVec(in, &m.points) && ReadVec(in, &m.normals) && ReadVec(in, &m.keypoints) && ReadVec(in, &m.features);
    if (ok && m.keypoints.size() == m.features.size() && !m.points.empty()) {
      FillGrid(m, o.grid_margin_m);
      m.from_cache = true;
      return model;
    }
    m.points.clear(), m.normals.clear(), m.keypoints.clear(), m.features.clear();  // torn cache: rebuild
  }

  // Area-weighted samples of the triangles, with the face normals.
  std::vector<Eigen::Vector3f> a, b, c;
  for (const MeshPrimitive& p : mesh.primitives) {
    for (size_t i = 0; i + 2 < p.indices.size(); i += 3) {
      a.push_back(p.positions[p.indices[i]] * static_cast<float>(scale));
      b.push_back(p.positions[p.indices[i + 1]] * static_cast<float>(scale));
      c.push_back(p.positions[p.indices[i + 2]] * static_cast<float>(scale));
    }
  }
  std::vector<double> area(a.size());
  for (size_t i = 0; i < a.size(); ++i) area[i] = 0.5 * (b[i] - a[i]).cross(c[i] - a[i]).norm();
  const double total = std::accumulate(area.begin(), area.end(), 0.0);
  if (a.empty() || !(total > 0)) throw InputError({mesh.source, 0, 0, ""}, "the mesh has no faces to track");
  std::mt19937_64 rng(o.seed);
  std::discrete_distribution<size_t> pick(area.begin(), area.end());
  std::uniform_real_distribution<float> u(0, 1);
  // Oversampled, then only what a sensor above the bench can see.
  std::vector<Eigen::Vector3f> cand, cand_n;
  const int candidates = o.visible_only ? 4 * o.points : o.points;
  for (int k = 0; k < candidates; ++k) {
    const size_t t = pick(rng);
    float r1 = std::sqrt(u(rng)), r2 = u(rng);
    cand.push_back((1 - r1) * a[t] + r1 * (1 - r2) * b[t] + r1 * r2 * c[t]);
    cand_n.push_back((b[t] - a[t]).cross(c[t] - a[t]).normalized());
  }
  std::vector<bool> keep(cand.size(), true);
  if (o.visible_only) {
    // Seen from above: turned so that the part's up is +z.
    const Eigen::Matrix3f up_from_model =
        Eigen::Quaternionf::FromTwoVectors(o.up_in_model.normalized().cast<float>(), Eigen::Vector3f::UnitZ())
            .toRotationMatrix();
    auto turned = [&](const std::vector<Eigen::Vector3f>& v) {
      std::vector<Eigen::Vector3f> r(v.size());
      for (size_t i = 0; i < v.size(); ++i) r[i] = up_from_model * v[i];
      return r;
    };
    keep = VisibleFromAbove(turned(a), turned(b), turned(c), turned(cand));
  }
  for (size_t k = 0; k < cand.size() && static_cast<int>(m.points.size()) < o.points; ++k) {
    if (!keep[k]) continue;
    m.points.push_back(cand[k]);
    m.normals.push_back(cand_n[k]);
  }
  if (m.points.size() < 50)
    throw InputError({mesh.source, 0, 0, ""}, "too little of the mesh is visible from above to track it");
  m.keypoints = Keypoints(m.points, o.keypoint_voxel_m, o.iss_keypoints);
  m.features = o.visible_only ? ComputeFpfh(m.points, m.normals, m.keypoints, o.feature_radius_m)
                              : ComputeFpfhOneSided(m.points, m.normals, m.keypoints, o.feature_radius_m);
  FillGrid(m, o.grid_margin_m);
  if (!cache_path.empty()) {
    std::ostringstream os;
    WriteVec(os, m.points);
    WriteVec(os, m.normals);
    WriteVec(os, m.keypoints);
    WriteVec(os, m.features);
    WriteFileAtomically(cache_path, os.str());
  }
  return model;
}

}  // namespace sar::registration
