#include "sar/recon/fusion.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <opencv2/core.hpp>
#include <unordered_map>
#include <unordered_set>

#include "free_space.h"
#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar::recon {

const OptionTable<FusionOptions>& FusionOptions::Table() {
  using O = FusionOptions;
  static const OptionTable<O> table =
      OptionTable<O>()
          .Add("voxel_m", &O::voxel_m, Range::Above(0))
          .Add("truncation_m", &O::truncation_m, Range::Above(0))
          .Add("behind_m", &O::behind_m, Range::Above(0))
          .Add("max_weight", &O::max_weight, Range::AtLeast(1))
          .Add("max_depth_m", &O::max_depth_m, Range::Above(0))
          .Custom("region_min", [](const YamlNode& n, O* o) { o->region.min() = n.AsVector3(); })
          .Custom("region_max", [](const YamlNode& n, O* o) { o->region.max() = n.AsVector3(); })
          .Rule([](const O& o) { return o.truncation_m > o.voxel_m ? "" : "truncation_m must be above voxel_m"; })
          .Rule([](const O& o) { return o.behind_m <= o.truncation_m ? "" : "behind_m must be at most truncation_m"; })
          .Rule([](const O& o) {
            return o.region.isEmpty() ? "the region is empty: region_max must be above region_min on every axis" : "";
          });
  return table;
}
bool FusionOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void FusionOptions::Check() const { Table().Check(*this); }

const OptionTable<CarveOptions>& CarveOptions::Table() {
  using O = CarveOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("margin_m", &O::margin_m, Range::Above(0))
                                          .Add("unseen_margin_m", &O::unseen_margin_m, Range::Above(0))
                                          .Add("min_views", &O::min_views, Range::AtLeast(1))
                                          .Add("support_z_m", &O::support_z_m);
  return table;
}

namespace {

constexpr int kB = 8;  // voxels per block edge
constexpr int kVoxels = kB * kB * kB;

struct Block {
  std::array<float, kVoxels> sdf;     // truncated signed distance / truncation, -1 .. 1 (positive: free space)
  std::array<float, kVoxels> weight;  // 0: never seen
  Block() { sdf.fill(1.0f), weight.fill(0.0f); }
};

int64_t BlockKey(int x, int y, int z) {
  return ((static_cast<int64_t>(x) + (1 << 20)) << 42) | ((static_cast<int64_t>(y) + (1 << 20)) << 21) |
         (static_cast<int64_t>(z) + (1 << 20));
}
Eigen::Vector3i FromBlockKey(int64_t k) {
  return {static_cast<int>((k >> 42) & ((1 << 21) - 1)) - (1 << 20),
          static_cast<int>((k >> 21) & ((1 << 21) - 1)) - (1 << 20),
          static_cast<int>(k & ((1 << 21) - 1)) - (1 << 20)};
}
int FloorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

}  // namespace

struct TsdfFusion::Impl {
  PinholeCamera k;
  FusionOptions o;
  std::vector<Eigen::Vector3f> rays;  // z = 1 per pixel (0 where the lens has none)
  std::unordered_map<int64_t, std::unique_ptr<Block>> blocks;

  // A voxel's value by global voxel index; nullptr outside allocated blocks.
  const Block* BlockAt(const Eigen::Vector3i& v, int* local) const {
    const int bx = FloorDiv(v.x(), kB), by = FloorDiv(v.y(), kB), bz = FloorDiv(v.z(), kB);
    const auto it = blocks.find(BlockKey(bx, by, bz));
    if (it == blocks.end()) return nullptr;
    *local = ((v.z() - bz * kB) * kB + (v.y() - by * kB)) * kB + (v.x() - bx * kB);
    return it->second.get();
  }
  int Crop(const DepthFrame& f,
           const Pose& object_from_depth,
           std::vector<float>* depth,
           std::vector<Block*>* work,
           std::vector<Eigen::Vector3i>* origin);
  /// The cube of voxel centres at (x, y, z) of `block`: true with its corners' values and global
  /// indices when every corner is observed and the surface crosses it.
  bool CubeAt(const Block& block,
              const Eigen::Vector3i& origin,
              int x,
              int y,
              int z,
              std::array<float, 8>* f,
              std::array<Eigen::Vector3i, 8>* g) const;
  void Update(const std::vector<float>& depth,
              int w,
              int h,
              const Pose& object_from_depth,
              const std::vector<Block*>& work,
              const std::vector<Eigen::Vector3i>& origin);
};

TsdfFusion::TsdfFusion(const PinholeCamera& k, FusionOptions o) : impl_(std::make_unique<Impl>()) {
  o.Check();
  impl_->k = k, impl_->o = o;
  impl_->rays = k.PixelRays();
}

TsdfFusion::~TsdfFusion() = default;
size_t TsdfFusion::blocks() const { return impl_->blocks.size(); }

// 1. The frame cropped to the region (depth in metres, 0: none), and the blocks within the
//    truncation band of its readings (allocated here); the readings kept.
int TsdfFusion::Impl::Crop(const DepthFrame& f,
                           const Pose& object_from_depth,
                           std::vector<float>* depth_out,
                           std::vector<Block*>* work_out,
                           std::vector<Eigen::Vector3i>* origin_out) {
  const Eigen::Matrix3f r = object_from_depth.RotationMatrix().cast<float>();
  const Eigen::Vector3f t = object_from_depth.translation().cast<float>();
  const Eigen::AlignedBox3f region = o.region.cast<float>();
  const float voxel = static_cast<float>(o.voxel_m), trunc = static_cast<float>(o.truncation_m);
  const float block_m = voxel * kB;
  const float max_mm = static_cast<float>(o.max_depth_m * 1000);
  // Blocks are found from every second pixel: blocks are 12 mm, pixels ~1 mm.
  std::vector<float>& depth = *depth_out;
  depth.assign(rays.size(), 0.0f);
  std::unordered_set<int64_t> touched;
  int kept = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const uint16_t mm = f.depth_mm[i];
    if (mm == 0 || mm > max_mm || rays[i].z() == 0) continue;
    const float z = mm * 0.001f;
    const Eigen::Vector3f p = r * (rays[i] * z) + t;
    if (!region.contains(p)) continue;
    depth[i] = z;
    ++kept;
    const int x = static_cast<int>(i % f.width), y = static_cast<int>(i / f.width);
    if ((x | y) & 1) continue;
    const Eigen::Vector3f dir = r * rays[i].normalized();
    for (float s = -trunc; s <= trunc + 1e-6f; s += trunc) {
      const Eigen::Vector3f q = (p + s * dir) / block_m;
      touched.insert(BlockKey(static_cast<int>(std::floor(q.x())),
                              static_cast<int>(std::floor(q.y())),
                              static_cast<int>(std::floor(q.z()))));
    }
  }
  std::vector<Block*>& work = *work_out;
  std::vector<Eigen::Vector3i>& origin = *origin_out;
  work.clear(), origin.clear();
  work.reserve(touched.size());
  for (int64_t key : touched) {
    auto& b = blocks[key];
    if (!b) b = std::make_unique<Block>();
    work.push_back(b.get());
    origin.push_back(FromBlockKey(key) * kB);
  }
  return kept;
}

// 2. Each voxel of the blocks: projected into the frame, its signed distance along the axis to
//    the reading there, truncated, averaged into the running mean (KinectFusion).
void TsdfFusion::Impl::Update(const std::vector<float>& depth,
                              int w,
                              int h,
                              const Pose& object_from_depth,
                              const std::vector<Block*>& work,
                              const std::vector<Eigen::Vector3i>& origin) {
  const float voxel = static_cast<float>(o.voxel_m), trunc = static_cast<float>(o.truncation_m);
  const Pose depth_from_object = object_from_depth.Inverse();
  const Eigen::Matrix3f dr = depth_from_object.RotationMatrix().cast<float>();
  const Eigen::Vector3f dt = depth_from_object.translation().cast<float>();
  const bool ideal = k.distortion.IsZero() && k.skew == 0;
  const float fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy), cx = static_cast<float>(k.cx),
              cy = static_cast<float>(k.cy);
  const float max_w = static_cast<float>(o.max_weight);
  const float behind = static_cast<float>(o.behind_m);
  cv::parallel_for_(cv::Range(0, static_cast<int>(work.size())), [&](const cv::Range& range) {
    for (int bi = range.start; bi < range.end; ++bi) {
      Block& b = *work[bi];
      const Eigen::Vector3i& corner = origin[bi];
      for (int z = 0; z < kB; ++z) {
        for (int y = 0; y < kB; ++y) {
          for (int x = 0; x < kB; ++x) {
            const Eigen::Vector3f v =
                voxel * Eigen::Vector3f(corner.x() + x + 0.5f, corner.y() + y + 0.5f, corner.z() + z + 0.5f);
            const Eigen::Vector3f p = dr * v + dt;
            if (p.z() <= 0) continue;
            int u, vv;
            if (ideal) {
              u = static_cast<int>(std::lround(fx * p.x() / p.z() + cx));
              vv = static_cast<int>(std::lround(fy * p.y() / p.z() + cy));
            } else {
              const Eigen::Vector2d px = k.Project(p.cast<double>());
              u = static_cast<int>(std::lround(px.x())), vv = static_cast<int>(std::lround(px.y()));
            }
            if (u < 0 || vv < 0 || u >= w || vv >= h) continue;
            const float d = depth[static_cast<size_t>(vv) * w + u];
            if (d == 0) continue;
            const float sdf = d - p.z();
            if (sdf < -behind) continue;  // behind the surface: unknown
            const float value = std::min(1.0f, sdf / trunc);
            const int i = (z * kB + y) * kB + x;
            const float wo = b.weight[i];
            b.sdf[i] = (b.sdf[i] * wo + value) / (wo + 1);
            b.weight[i] = std::min(max_w, wo + 1);
          }
        }
      }
    }
  });
}

int TsdfFusion::Integrate(const DepthFrame& f, const Pose& object_from_depth) {
  Impl& m = *impl_;
  if (f.width != m.k.width || f.height != m.k.height || f.depth_mm.size() != m.rays.size()) {
    throw InputError({"", 0, 0, "depth frame"},
                     "a depth frame of another size than the sensor's (" + std::to_string(f.width) + "x" +
                         std::to_string(f.height) + ")");
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<float> depth;
  std::vector<Block*> work;
  std::vector<Eigen::Vector3i> origin;
  const int kept = m.Crop(f, object_from_depth, &depth, &work, &origin);
  m.Update(depth, f.width, f.height, object_from_depth, work, origin);
  ++frames_;
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return kept;
}

namespace {

// Cube corners (voxel centres) and the six tetrahedra around the diagonal 0-6: neighbouring cubes
// split their shared face along the same diagonal, so the surface has no cracks.
constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
constexpr int kTets[6][4] = {{0, 5, 1, 6}, {0, 1, 2, 6}, {0, 2, 3, 6}, {0, 3, 7, 6}, {0, 7, 4, 6}, {0, 4, 5, 6}};

// Marching tetrahedra into one mesh, with a vertex shared by every triangle on its voxel edge.
class TetMesher {
 public:
  explicit TetMesher(float voxel) : voxel_(voxel) {}

  // One cube: its corners' values f at global voxel indices g; with `seen`, a vertex is marked seen
  // when both corners of its edge are.
  void Cube(const std::array<float, 8>& f,
            const std::array<Eigen::Vector3i, 8>& g,
            const std::array<uint8_t, 8>* seen = nullptr) {
    seen_corner_ = seen;
    for (const auto& t : kTets) {
      std::array<int, 4> in, out;
      int ni = 0, no = 0;
      for (int c : t) (f[c] < 0 ? in[ni++] : out[no++]) = c;
      if (ni == 0 || no == 0) continue;
      Eigen::Vector3f cin = Eigen::Vector3f::Zero(), cout = Eigen::Vector3f::Zero();
      for (int i = 0; i < ni; ++i) cin += Position(g[in[i]]) / static_cast<float>(ni);
      for (int i = 0; i < no; ++i) cout += Position(g[out[i]]) / static_cast<float>(no);
      const Eigen::Vector3f outward = cout - cin;  // towards free space
      auto vertex = [&](int a, int b) { return Vertex(f, g, a, b); };
      if (ni == 1) {
        Emit(vertex(in[0], out[0]), vertex(in[0], out[1]), vertex(in[0], out[2]), outward);
      } else if (no == 1) {
        Emit(vertex(in[0], out[0]), vertex(in[1], out[0]), vertex(in[2], out[0]), outward);
      } else {  // two and two: a quad through the four crossing edges, in cyclic order
        const uint32_t ac = vertex(in[0], out[0]), ad = vertex(in[0], out[1]), bd = vertex(in[1], out[1]),
                       bc = vertex(in[1], out[0]);
        Emit(ac, ad, bd, outward);
        Emit(ac, bd, bc, outward);
      }
    }
  }

  // Drops degenerate triangles (two vertices on one edge crossing), then area-weighted normals.
  MeshPrimitive Finish() {
    std::vector<uint32_t> kept;
    kept.reserve(mesh_.indices.size());
    for (size_t i = 0; i + 2 < mesh_.indices.size(); i += 3) {
      const uint32_t a = mesh_.indices[i], b = mesh_.indices[i + 1], c = mesh_.indices[i + 2];
      if (a == b || b == c || a == c) continue;
      kept.insert(kept.end(), {a, b, c});
    }
    mesh_.indices.swap(kept);
    ComputeVertexNormals(mesh_);
    return std::move(mesh_);
  }
  std::vector<uint8_t>& seen() { return seen_; }            ///< per vertex, when the cubes carried it
  std::vector<Eigen::Vector3f>& inner() { return inner_; }  ///< per vertex then: its edge's inside corner

 private:
  struct EdgeHash {
    size_t operator()(const std::pair<int64_t, int64_t>& e) const {
      return std::hash<int64_t>()(e.first * 1000003 ^ e.second);
    }
  };
  Eigen::Vector3f Position(const Eigen::Vector3i& g) const {
    return voxel_ * (g.cast<float>() + Eigen::Vector3f::Constant(0.5f));
  }
  // The vertex where the surface crosses the edge between corners a and b.
  uint32_t Vertex(const std::array<float, 8>& f, const std::array<Eigen::Vector3i, 8>& g, int a, int b) {
    int64_t ka = BlockKey(g[a].x(), g[a].y(), g[a].z()), kb = BlockKey(g[b].x(), g[b].y(), g[b].z());
    if (ka > kb) std::swap(ka, kb), std::swap(a, b);
    const auto [it, fresh] = edge_vertex_.try_emplace({ka, kb}, static_cast<uint32_t>(mesh_.positions.size()));
    if (fresh) {
      const float s = f[a] / (f[a] - f[b]);
      mesh_.positions.push_back(Position(g[a]) + s * (Position(g[b]) - Position(g[a])));
      if (seen_corner_) {
        seen_.push_back((*seen_corner_)[a] && (*seen_corner_)[b]);
        inner_.push_back(Position(f[a] < 0 ? g[a] : g[b]));
      }
    }
    return it->second;
  }
  void Emit(uint32_t i0, uint32_t i1, uint32_t i2, const Eigen::Vector3f& out) {
    const Eigen::Vector3f n =
        (mesh_.positions[i1] - mesh_.positions[i0]).cross(mesh_.positions[i2] - mesh_.positions[i0]);
    if (n.dot(out) < 0) std::swap(i1, i2);
    mesh_.indices.insert(mesh_.indices.end(), {i0, i1, i2});
  }

  float voxel_;
  MeshPrimitive mesh_;
  const std::array<uint8_t, 8>* seen_corner_ = nullptr;
  std::vector<uint8_t> seen_;
  std::vector<Eigen::Vector3f> inner_;
  std::unordered_map<std::pair<int64_t, int64_t>, uint32_t, EdgeHash> edge_vertex_;
};

}  // namespace

bool TsdfFusion::Impl::CubeAt(const Block& block,
                              const Eigen::Vector3i& origin,
                              int x,
                              int y,
                              int z,
                              std::array<float, 8>* f,
                              std::array<Eigen::Vector3i, 8>* g) const {
  bool any_in = false, any_out = false;
  for (int c = 0; c < 8; ++c) {
    (*g)[c] = origin + Eigen::Vector3i(x + kCorner[c][0], y + kCorner[c][1], z + kCorner[c][2]);
    int local = 0;
    const Block* b = (x + kCorner[c][0] < kB && y + kCorner[c][1] < kB && z + kCorner[c][2] < kB)
                         ? &block
                         : BlockAt((*g)[c], &local);
    if (b == &block) local = ((z + kCorner[c][2]) * kB + (y + kCorner[c][1])) * kB + (x + kCorner[c][0]);
    if (!b || b->weight[local] == 0) return false;
    (*f)[c] = b->sdf[local];
    (f->at(c) < 0 ? any_in : any_out) = true;
  }
  return any_in && any_out;
}

MeshPrimitive TsdfFusion::ExtractMesh() const {
  const Impl& m = *impl_;
  TetMesher mesher(static_cast<float>(m.o.voxel_m));
  std::array<float, 8> f;
  std::array<Eigen::Vector3i, 8> g;
  for (const auto& [key, block] : m.blocks) {
    const Eigen::Vector3i o = FromBlockKey(key) * kB;
    for (int z = 0; z < kB; ++z) {
      for (int y = 0; y < kB; ++y) {
        for (int x = 0; x < kB; ++x) {
          if (m.CubeAt(*block, o, x, y, z, &f, &g)) mesher.Cube(f, g);
        }
      }
    }
  }
  return mesher.Finish();
}

CarvedMesh TsdfFusion::ExtractCarvedMesh(const std::vector<DepthView>& views, const CarveOptions& co) const {
  const Impl& m = *impl_;
  const auto t0 = std::chrono::steady_clock::now();
  CarvedMesh out;
  const float voxel = static_cast<float>(m.o.voxel_m);
  // 1. The grid: every voxel the field saw, two voxels more around it (outside), and down to one
  //    layer under the support.
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(std::numeric_limits<int>::max()), hi = -lo;
  for (const auto& [key, block] : m.blocks) {
    const Eigen::Vector3i o = FromBlockKey(key) * kB;
    for (int i = 0; i < kVoxels; ++i) {
      if (block->weight[i] == 0) continue;
      const Eigen::Vector3i v = o + Eigen::Vector3i(i % kB, (i / kB) % kB, i / (kB * kB));
      lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
    }
  }
  if (lo.x() > hi.x()) return out;
  const int support = static_cast<int>(std::floor(co.support_z_m / voxel - 0.5));  // last layer below it
  lo -= Eigen::Vector3i::Constant(2), hi += Eigen::Vector3i::Constant(2);
  lo.z() = support;
  const Eigen::Vector3i n = hi - lo + Eigen::Vector3i::Ones();
  const size_t count = static_cast<size_t>(n.x()) * n.y() * n.z();
  auto index = [&](int x, int y, int z) { return (static_cast<size_t>(z) * n.y() + y) * n.x() + x; };
  auto centre = [&](int x, int y, int z) {
    return Eigen::Vector3f(voxel * ((lo + Eigen::Vector3i(x, y, z)).cast<float>() + Eigen::Vector3f::Constant(0.5f)));
  };
  std::vector<float> field(count, 1.0f);
  std::vector<uint8_t> observed(count, 0);
  // The first layer whose centre is in the region: below it the bench was cut away.
  const int cut = std::max(1, static_cast<int>(std::ceil(m.o.region.min().z() / voxel - 0.5)) - lo.z());

  // 2. Each voxel: empty when views saw past it (+1); else the field's value where it was seen;
  //    else solid, unseen: a little under zero, so that the surface between it and what is empty
  //    hugs it (what no view saw is the least it can be). The outermost voxels and those under
  //    the support are outside.
  const FreeSpace free_space(m.k, views, co.margin_m, co.min_views, co.unseen_margin_m);
  constexpr float kUnseen = -0.02f;
  auto under_bench = [&co](const Eigen::Vector3f& c) {
    for (const Eigen::Vector4d& b : co.benches) {
      if (b.head<3>().dot(c.cast<double>()) + b.w() < -0.002) return true;
    }
    return false;
  };
  std::vector<size_t> tally(static_cast<size_t>(n.z()) * 2, 0);  // per layer: empty, unseen
  cv::parallel_for_(cv::Range(cut, n.z() - 1), [&](const cv::Range& range) {
    for (int z = range.start; z < range.end; ++z) {
      for (int y = 1; y + 1 < n.y(); ++y) {
        for (int x = 1; x + 1 < n.x(); ++x) {
          const size_t i = index(x, y, z);
          int local = 0;
          const Block* b = m.BlockAt(lo + Eigen::Vector3i(x, y, z), &local);
          const bool in_field = b && b->weight[local] > 0;
          if (in_field && b->sdf[local] >= 0) {  // in front of a surface the field saw: empty, and seen
            field[i] = b->sdf[local], observed[i] = 1;
          } else if (free_space.Empty(centre(x, y, z),
                                      in_field ? FreeSpace::Space::kSeen : FreeSpace::Space::kUnseen) ||
                     under_bench(centre(x, y, z))) {
            field[i] = 1.0f, ++tally[2 * z];
          } else if (in_field) {
            field[i] = b->sdf[local], observed[i] = 1;
          } else {
            field[i] = kUnseen, ++tally[2 * z + 1];
          }
        }
      }
    }
  });
  for (int z = 0; z < n.z(); ++z) out.empty_voxels += tally[2 * z], out.unseen_voxels += tally[2 * z + 1];
  // Under the cut, down to the support: the field as it is at the cut (the part stands on the
  // support where its section there is solid), marked unseen. Where the cut's section is empty
  // but the views read a surface above the support and under the cut (a tray's floor thinner
  // than the cut: the median of the readings in the column, by the views from above the
  // support, lies more than kFloor above it), the part is solid up to that surface, and that
  // surface is seen.
  const float support_m = static_cast<float>(co.support_z_m), cut_m = voxel * static_cast<float>(lo.z() + cut);
  constexpr float kBin = 0.0005f, kFloor = 0.0015f;
  const int bins = static_cast<int>(std::ceil((cut_m - support_m) / kBin)) + 4;  // 2 mm under the support too
  std::vector<uint16_t> heights(static_cast<size_t>(n.x()) * n.y() * bins, 0);
  for (const DepthView& view : views) {
    const Eigen::Matrix3f r = view.object_from_depth.RotationMatrix().cast<float>();
    const Eigen::Vector3f t = view.object_from_depth.translation().cast<float>();
    if (t.z() <= support_m) continue;  // a view of another pass, from under this support
    for (size_t i = 0; i < view.depth_mm->size() && i < m.rays.size(); i += 2) {
      const uint16_t mm = (*view.depth_mm)[i];
      if (mm == 0 || m.rays[i].z() == 0) continue;
      const Eigen::Vector3f p = r * (m.rays[i] * (mm * 0.001f)) + t;
      const int bin = static_cast<int>(std::floor((p.z() - support_m) / kBin)) + 4;
      if (bin < 0 || bin >= bins) continue;
      const int x = static_cast<int>(std::floor(p.x() / voxel)) - lo.x(),
                y = static_cast<int>(std::floor(p.y() / voxel)) - lo.y();
      if (x < 1 || y < 1 || x + 1 >= n.x() || y + 1 >= n.y()) continue;
      uint16_t& c = heights[(static_cast<size_t>(y) * n.x() + x) * bins + bin];
      c = static_cast<uint16_t>(std::min(65535, c + 1));
    }
  }
  const float trunc = static_cast<float>(m.o.truncation_m);
  for (int y = 1; y + 1 < n.y(); ++y) {
    for (int x = 1; x + 1 < n.x(); ++x) {
      float floor_m = -1;
      if (field[index(x, y, cut)] >= 0) {
        const uint16_t* h = &heights[(static_cast<size_t>(y) * n.x() + x) * bins];
        int total = 0;
        for (int b = 0; b < bins; ++b) total += h[b];
        for (int b = 0, below = 0; b < bins && total > 0; ++b) {
          below += h[b];
          if (2 * below >= total) {
            const float median = support_m + (static_cast<float>(b - 4) + 0.5f) * kBin;
            if (median > support_m + kFloor) floor_m = median;
            break;
          }
        }
      }
      for (int z = 1; z < cut; ++z) {
        if (floor_m < 0) {
          field[index(x, y, z)] = field[index(x, y, cut)];
          continue;
        }
        // The floor's top was read: the voxels round it are seen (what lies under it is not).
        const float zc = centre(x, y, z).z();
        field[index(x, y, z)] = std::clamp((zc - floor_m) / trunc, -1.0f, 1.0f);
        observed[index(x, y, z)] = zc > floor_m - voxel;
      }
    }
  }

  // 3. Marching tetrahedra over the grid.
  TetMesher mesher(voxel);
  std::array<float, 8> f;
  std::array<Eigen::Vector3i, 8> g;
  std::array<uint8_t, 8> s;
  for (int z = 0; z + 1 < n.z(); ++z) {
    for (int y = 0; y + 1 < n.y(); ++y) {
      for (int x = 0; x + 1 < n.x(); ++x) {
        bool any_in = false, any_out = false;
        for (int c = 0; c < 8; ++c) {
          const size_t i = index(x + kCorner[c][0], y + kCorner[c][1], z + kCorner[c][2]);
          f[c] = field[i], s[c] = observed[i];
          g[c] = lo + Eigen::Vector3i(x + kCorner[c][0], y + kCorner[c][1], z + kCorner[c][2]);
          (f[c] < 0 ? any_in : any_out) = true;
        }
        if (any_in && any_out) mesher.Cube(f, g, &s);
      }
    }
  }
  out.seen = std::move(mesher.seen());
  std::vector<Eigen::Vector3f> inner = std::move(mesher.inner());
  out.mesh = mesher.Finish();

  // 4. A vertex lies between a voxel that is not known empty and one that may be; where a view
  //    saw past the vertex itself, it moves along its edge towards the first (bisection), so no
  //    vertex lies where the views saw empty space. Above the cut only: under it nothing was read.
  //    A guessed vertex borders space the field did not reach, and takes its looser reading.
  const float cut_z = voxel * (lo.z() + cut);
  cv::parallel_for_(cv::Range(0, static_cast<int>(out.mesh.positions.size())), [&](const cv::Range& range) {
    for (int v = range.start; v < range.end; ++v) {
      Eigen::Vector3f& p = out.mesh.positions[v];
      const FreeSpace::Space space = out.seen[v] ? FreeSpace::Space::kSeen : FreeSpace::Space::kUnseen;
      if (p.z() < cut_z || !free_space.Empty(p, space)) continue;
      Eigen::Vector3f solid = inner[v], empty = p;
      for (int it = 0; it < 6; ++it) {
        const Eigen::Vector3f mid = 0.5f * (solid + empty);
        (free_space.Empty(mid, space) ? empty : solid) = mid;
      }
      p = solid;
    }
  });
  ComputeVertexNormals(out.mesh);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

SurfacePoints TsdfFusion::Surface() const { return SurfaceOf(ExtractMesh()); }

SurfacePoints TsdfFusion::SurfaceOf(const MeshPrimitive& mesh) const {
  // One point per voxel: the mean of the mesh's vertices in it (about three cross each voxel).
  const float inv = static_cast<float>(1.0 / impl_->o.voxel_m);
  struct Cell {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero(), normal = Eigen::Vector3f::Zero();
    int n = 0;
  };
  std::unordered_map<int64_t, Cell> cells;
  std::vector<int64_t> order;  // first-seen order: deterministic output
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const Eigen::Vector3f g = mesh.positions[i] * inv;
    const int64_t key = BlockKey(
        static_cast<int>(std::floor(g.x())), static_cast<int>(std::floor(g.y())), static_cast<int>(std::floor(g.z())));
    auto [it, fresh] = cells.try_emplace(key);
    if (fresh) order.push_back(key);
    it->second.sum += mesh.positions[i];
    it->second.normal += mesh.normals[i];
    ++it->second.n;
  }
  SurfacePoints s;
  for (int64_t key : order) {
    const Cell& c = cells[key];
    if (c.normal.norm() < 1e-6f) continue;
    s.points.push_back(c.sum / static_cast<float>(c.n));
    s.normals.push_back(c.normal.normalized());
  }
  return s;
}

}  // namespace sar::recon
