#include "sar/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <sstream>

#include "sar/assets/primitives.h"
#include "sar/camera/gl_projection.h"
#include "sar/core/error.h"
#include "sar/gfx/render_target.h"
#include "sar/gfx/renderer.h"

namespace sar::sim {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Per-pixel geometry of a view. Positions are rebuilt from the depth buffer along each canvas
// pixel's exact ray (24-bit depth: about 1 um at 1 m); normals and albedo are 8-bit, which is
// plenty for shading (0.5 degree) and reflectance. Reading back 12 bytes per pixel instead of
// 36 as floats is what makes this fast on llvmpipe.
struct GBuffer {
  int width = 0, height = 0;
  std::vector<float> position;  // 4 floats per pixel, workbench frame; w = 1 where valid
  Image normal, albedo;
  bool Valid(int x, int y) const { return position[(static_cast<size_t>(y) * width + x) * 4 + 3] > 0.5f; }
};

struct Sample {
  bool valid = false;
  Eigen::Vector3d p, n, albedo;
};

// The printed board: a texture of squares (64 px each) with a white margin.
Mesh ChessboardMesh(const rig::Chessboard& b) {
  const int sq_x = b.inner_cols + 1 + 2 * b.border_squares, sq_y = b.inner_rows + 1 + 2 * b.border_squares;
  const int px = 64;
  Image tex(sq_x * px, sq_y * px);
  for (int y = 0; y < tex.height; ++y) {
    for (int x = 0; x < tex.width; ++x) {
      const int i = x / px - b.border_squares, j = y / px - b.border_squares;
      const bool in_board = i >= 0 && j >= 0 && i <= b.inner_cols && j <= b.inner_rows;
      const uint8_t v = in_board && (i + j) % 2 == 0 ? 13 : 217;  // albedo 0.05 and 0.85
      uint8_t* p = tex.at(x, y);
      p[0] = p[1] = p[2] = v;
      p[3] = 255;
    }
  }
  // Board frame: origin at the first inner corner, x along the columns, y along the rows, z up.
  const float s = static_cast<float>(b.square_m);
  const float x0 = -s * (1 + b.border_squares), x1 = s * (b.inner_cols + b.border_squares);
  const float y0 = -s * (1 + b.border_squares), y1 = s * (b.inner_rows + b.border_squares);
  MeshPrimitive q;
  q.positions = {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
  q.normals.assign(4, Eigen::Vector3f::UnitZ());
  q.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};  // texture row 0 at the first row of squares (y0)
  q.indices = {0, 1, 2, 0, 2, 3};
  Mesh m = MakeMesh({q});
  m.textures.push_back(std::move(tex));
  m.materials[0].texture = 0;
  return m;
}

// A finger: a capsule-ish cylinder with a round tip at the origin, pointing along -z.
Mesh FingerMesh(double radius, double length) {
  const float r = static_cast<float>(radius), l = static_cast<float>(length);
  MeshPrimitive tip = Transformed(MakeUvSphere(r, 12, 16), Eigen::Affine3f(Eigen::Translation3f(0, 0, r)));
  MeshPrimitive body = Transformed(MakeCylinder(r, l, 16), Eigen::Affine3f(Eigen::Translation3f(0, 0, r + l / 2)));
  return MakeMesh({tip, body});
}

// A bin: a floor and four walls, open at the top; its frame at the footprint's centre on the bench.
Mesh BinMesh(const rig::SimBin& b) {
  const float x = static_cast<float>(b.size_m.x()), y = static_cast<float>(b.size_m.y());
  const float h = static_cast<float>(b.size_m.z()), w = static_cast<float>(b.wall_m);
  auto box = [](float sx, float sy, float sz, float cx, float cy, float cz) {
    return Transformed(MakeBox({sx, sy, sz}), Eigen::Affine3f(Eigen::Translation3f(cx, cy, cz)));
  };
  return MakeMesh({box(x, y, w, 0, 0, w / 2),
                   box(x, w, h, 0, (y - w) / 2, h / 2),
                   box(x, w, h, 0, -(y - w) / 2, h / 2),
                   box(w, y - 2 * w, h, (x - w) / 2, 0, h / 2),
                   box(w, y - 2 * w, h, -(x - w) / 2, 0, h / 2)});
}

// The mesh's vertices in metres (object frame), for where a hand grips a part.
std::vector<Eigen::Vector3d> ScaledVertices(const Mesh& m, double scale) {
  std::vector<Eigen::Vector3d> v;
  for (const MeshPrimitive& p : m.primitives)
    for (const Eigen::Vector3f& q : p.positions) v.push_back(q.cast<double>() * scale);
  return v;
}

// Where a hand takes hold of a part at `pose`: the middle of its footprint, at its top.
Eigen::Vector3d GripPoint(const std::vector<Eigen::Vector3d>& vertices, const Pose& pose) {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3d& v : vertices) box.extend(pose * v);
  return {box.center().x(), box.center().y(), box.max().z()};
}

// From a to b as u goes 0..1, easing in and out (a hand starts and stops smoothly).
double Ease(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * (3 - 2 * u);
}
Pose Between(const Pose& a, const Pose& b, double u) {
  const double e = Ease(u);
  return {a.rotation().slerp(e, b.rotation()), (1 - e) * a.translation() + e * b.translation()};
}
Eigen::Vector3d Between(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double u) {
  const double e = Ease(u);
  return (1 - e) * a + e * b;
}
// Where t lies in [t0, t0 + d] as 0..1.
double Phase(double t, double t0, double d) { return d > 0 ? (t - t0) / d : 1.0; }

void GaussianKernel(std::vector<float>& k, double sigma) {
  const int r = std::max(1, static_cast<int>(std::ceil(3 * sigma)));
  k.assign(2 * r + 1, 0);
  float sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = static_cast<float>(std::exp(-0.5 * i * i / (sigma * sigma)));
  for (auto& v : k) v /= sum;
}

// Separable Gaussian blur of a 3-channel float image, clamped at the borders.
void Blur(std::vector<float>& img, int w, int h, double sigma) {
  if (sigma <= 0.05) return;
  std::vector<float> k;
  GaussianKernel(k, sigma);
  const int r = static_cast<int>(k.size() / 2);
  std::vector<float> tmp(img.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        float s = 0;
        for (int i = -r; i <= r; ++i)
          s += k[i + r] * img[(static_cast<size_t>(y) * w + std::clamp(x + i, 0, w - 1)) * 3 + c];
        tmp[(static_cast<size_t>(y) * w + x) * 3 + c] = s;
      }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        float s = 0;
        for (int i = -r; i <= r; ++i)
          s += k[i + r] * tmp[(static_cast<size_t>(std::clamp(y + i, 0, h - 1)) * w + x) * 3 + c];
        img[(static_cast<size_t>(y) * w + x) * 3 + c] = s;
      }
}

// Standard normal samples for sensor noise, deterministic for (seed, frame) and about 20x faster
// than std::normal_distribution, which dominated the camera synthesis time. A per-frame xorshift
// generator picks one of 2^16 equally likely slices of the normal distribution; the table holds
// each slice's median (the inverse CDF at its middle). The two outermost slices (beyond 4.17
// sigma) are drawn exactly, by Marsaglia's tail method (1964), so the tails are not capped: a
// real sensor's rare large errors occur here as often as the normal law says.
class GaussianNoise {
 public:
  explicit GaussianNoise(uint64_t seed) : state_(seed * 0x9E3779B97F4A7C15ull | 1) {}
  float operator()() {
    const uint64_t r = Next();
    const size_t i = r >> 48;
    if (i != 0 && i != kSlices - 1) return Table()[i];
    const double tail = Edge();  // the outermost slice: |x| > Edge(), drawn from the tail itself
    for (;;) {
      const double u1 = Uniform(), u2 = Uniform();
      const double x = std::sqrt(tail * tail - 2 * std::log(u1));
      if (u2 * x <= tail) return static_cast<float>(i == 0 ? -x : x);
    }
  }

 private:
  static constexpr size_t kSlices = size_t{1} << 16;
  uint64_t Next() {
    state_ ^= state_ >> 12, state_ ^= state_ << 25, state_ ^= state_ >> 27;
    return state_ * 0x2545F4914F6CDD1Dull;
  }
  double Uniform() { return (static_cast<double>(Next() >> 11) + 0.5) * 0x1.0p-53; }  // in (0, 1)
  // The inverse of the standard normal CDF: Newton on erfc from 0.8 x sqrt(-2 ln p), to 1e-13
  // (the table's moments and tails are checked by sim/simulator_test).
  static double Quantile(double p) {
    double x = p < 0.5 ? -std::sqrt(-2 * std::log(p)) : std::sqrt(-2 * std::log(1 - p));
    x = x * 0.8;
    for (int k = 0; k < 60; ++k) {
      const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
      const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2 * M_PI);
      const double step = (cdf - p) / std::max(pdf, 1e-300);
      x -= step;
      if (std::abs(step) < 1e-13) break;
    }
    return x;
  }
  static double Edge() {
    static const double edge = -Quantile(1.0 / kSlices);
    return edge;
  }
  static const std::vector<float>& Table() {
    static const std::vector<float> table = [] {
      std::vector<float> t(kSlices);
      for (size_t i = 0; i < kSlices; ++i) t[i] = static_cast<float>(Quantile((i + 0.5) / kSlices));
      return t;
    }();
    return table;
  }
  uint64_t state_;
};

// A unit-variance noise field correlated over a `window` x `window` box: the block matcher of a
// structured-light sensor averages its error over its correlation window (Kinect v1: 9 x 9).
// The field is w x h, drawn for the pixels [x0, x1) x [y0, y1) alone (0 elsewhere): the white
// noise under them reaches half a window further, clamped at the image's border, so a part of
// the frame has the statistics of a whole one (and the whole frame is the rectangle of all).
std::vector<float> CorrelatedField(int w, int h, const PixelRect& rect, int window, GaussianNoise& normal) {
  const int r = window / 2;
  const int wx0 = std::max(rect.x0 - r, 0), wx1 = std::min(rect.x1 + r, w);
  const int wy0 = std::max(rect.y0 - r, 0), wy1 = std::min(rect.y1 + r, h);
  std::vector<float> white(static_cast<size_t>(w) * h), rows(white.size()), out(white.size());
  for (int y = wy0; y < wy1; ++y)
    for (int x = wx0; x < wx1; ++x) white[static_cast<size_t>(y) * w + x] = normal();
  // A separable box sum (clamped at the borders), divided by the window's side: unit variance.
  for (int y = wy0; y < wy1; ++y) {
    for (int x = rect.x0; x < rect.x1; ++x) {
      float sum = 0;
      for (int i = -r; i <= r; ++i) sum += white[static_cast<size_t>(y) * w + std::clamp(x + i, 0, w - 1)];
      rows[static_cast<size_t>(y) * w + x] = sum;
    }
  }
  const float norm = 1.0f / static_cast<float>(2 * r + 1);
  for (int y = rect.y0; y < rect.y1; ++y) {
    for (int x = rect.x0; x < rect.x1; ++x) {
      float sum = 0;
      for (int i = -r; i <= r; ++i) sum += rows[static_cast<size_t>(std::clamp(y + i, 0, h - 1)) * w + x];
      out[static_cast<size_t>(y) * w + x] = sum * norm;
    }
  }
  return out;
}

// The device's fixed disparity error (pixels, RMS `rms_px` over the image): a smooth field of a
// few low spatial frequencies (periods of 0.75 to 3 image widths) and a radial term,
// drawn from the rig's seed. Herrera et al. 2012 and Smisek et al. 2011 measure such a pattern,
// fixed per device, of a few mm at 1 m; a disparity offset gives a depth error growing as z^2.
std::vector<float> WarpField(int w, int h, double rms_px, uint64_t seed) {
  std::mt19937_64 rng(seed * 0x2545F4914F6CDD1Dull + 77);
  std::uniform_real_distribution<double> u(0, 1);
  struct Wave {
    double fx, fy, phase, amp;
  };
  std::vector<Wave> waves;
  for (int k = 0; k < 6; ++k) {
    const double period = (0.75 + 2.25 * u(rng)) * std::max(w, h), angle = 2 * M_PI * u(rng);
    waves.push_back({std::cos(angle) / period, std::sin(angle) / period, 2 * M_PI * u(rng), 0.5 + u(rng)});
  }
  const double radial = 2 * u(rng) - 1;
  std::vector<float> field(static_cast<size_t>(w) * h);
  double sum = 0, sum2 = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double v = 0;
      for (const Wave& wv : waves) v += wv.amp * std::cos(2 * M_PI * (wv.fx * x + wv.fy * y) + wv.phase);
      const double rx = (x - w / 2.0) / (w / 2.0), ry = (y - h / 2.0) / (w / 2.0);
      v += 2 * radial * (rx * rx + ry * ry);
      field[static_cast<size_t>(y) * w + x] = static_cast<float>(v);
      sum += v, sum2 += v * v;
    }
  }
  const double n = static_cast<double>(field.size()), mean = sum / n;
  const double sd = std::sqrt(std::max(sum2 / n - mean * mean, 1e-12));
  for (float& v : field) v = static_cast<float>((v - mean) / sd * rms_px);
  return field;
}

}  // namespace

struct Simulator::Impl {
  rig::Rig rig;  ///< the truth
  // What the devices say of themselves on their frames: a depth sensor its factory intrinsics,
  // a camera what the rig believes (the truth stays in the twin).
  PinholeCamera stated_camera_k, stated_depth_k;
  gfx::Platform& platform;
  gfx::Renderer renderer;
  std::map<const Mesh*, std::unique_ptr<gfx::GpuMesh>> gpu;
  std::shared_ptr<const Mesh> bench, board, finger;
  double finger_scale = 1.0, finger_azimuth_deg = 0.0;  ///< SetFinger
  // The depth sensor's true depth for the last scene state (RenderDepth reuses it while nothing moves).
  std::string depth_key;
  std::vector<double> depth_z;
  std::vector<uint8_t> depth_edge;
  std::vector<double> depth_far;       ///< at a depth jump: the far side's depth (mixed pixels)
  std::vector<float> depth_return;     ///< the light a surface returns (DepthDevice::min_return); empty: not needed
  std::vector<float> depth_multipath;  ///< time of flight: the depth error of one-bounce light, metres
  std::vector<float> warp_px;          ///< the device's fixed disparity error (structured light), pixels
  std::vector<std::shared_ptr<const Mesh>> part_meshes, bin_meshes;
  std::vector<std::vector<Eigen::Vector3d>> part_vertices;  ///< per part, metres, object frame
  std::vector<rig::Carry> carries;                          ///< Play: in time order
  // Per view: the remap from output pixels to a distortion-free canvas, and the canvas target.
  struct ViewCache {
    DistortionRemap remap;
    std::unique_ptr<gfx::RenderTarget> target;
  };
  static constexpr ClipRange kClip{0.05, 10.0};
  ViewCache camera_view, projector_view, depth_view, emitter_view;

  Impl(rig::Rig r, gfx::Platform& p) : rig(std::move(r)), platform((p.MakeCurrent(), p)) {
    const rig::SimScene& s = rig.scene;
    bench = std::make_shared<const Mesh>(
        MakeMesh({MakeQuad(static_cast<float>(s.bench_size_m.x()), static_cast<float>(s.bench_size_m.y()))}));
    if (s.has_chessboard) board = std::make_shared<const Mesh>(ChessboardMesh(s.chessboard));
    finger = std::make_shared<const Mesh>(FingerMesh(s.finger_radius_m, s.finger_length_m));
    for (const rig::SimBin& b : s.bins) bin_meshes.push_back(std::make_shared<const Mesh>(BinMesh(b)));
    for (rig::SimPart& part : rig.scene.parts) {
      try {
        part_meshes.push_back(std::make_shared<const Mesh>(LoadMesh(part.mesh)));
      } catch (const InputError& e) {
        throw InputError({rig.source, 0, 0, "scene.parts." + part.name + ".mesh"}, e.what());
      }
      part_vertices.push_back(ScaledVertices(*part_meshes.back(), part.scale));
      if (!part.in_bin.empty()) StandInBin(part, part_vertices.back());
    }
    Prepare(camera_view, rig.camera.intrinsics);
    Prepare(projector_view, rig.projector.intrinsics);
    Prepare(depth_view, rig.depth.intrinsics);
    if (rig.depth.ir_shadow) {
      // The emitter's pattern spreads wider than the IR camera sees: a wider, distortion-free view.
      PinholeCamera ek = rig.depth.intrinsics;
      ek.fx *= 0.8, ek.fy *= 0.8, ek.distortion = {}, ek.skew = 0;
      Prepare(emitter_view, ek);
    }
  }

  // A part that starts in a bin: turned as its pose says, its lowest point on the bin's floor,
  // the middle of its footprint at the pose's offset from the bin's centre.
  void StandInBin(rig::SimPart& part, const std::vector<Eigen::Vector3d>& vertices) {
    const auto& bins = rig.scene.bins;
    const auto bin =
        std::find_if(bins.begin(), bins.end(), [&](const rig::SimBin& b) { return b.name == part.in_bin; });
    SAR_CHECK_MSG(bin != bins.end(), "no bin named " << part.in_bin);
    const Pose turned(part.workbench_from_object.rotation(), Eigen::Vector3d::Zero());
    Eigen::AlignedBox3d box;
    for (const Eigen::Vector3d& v : vertices) box.extend(turned * v);
    const Eigen::Vector3d offset = part.workbench_from_object.translation();
    const Eigen::Vector3d floor(offset.x(), offset.y(), bin->wall_m);
    const Eigen::Vector3d footprint(box.center().x(), box.center().y(), box.min().z());
    part.workbench_from_object = bin->workbench_from_bin * Pose(turned.rotation(), floor - footprint);
  }

  int PartIndex(const std::string& name) const {
    for (size_t i = 0; i < rig.scene.parts.size(); ++i)
      if (rig.scene.parts[i].name == name) return static_cast<int>(i);
    return -1;
  }

  // Part i at time t: where it starts, moved by the carries up to t.
  Pose PartPoseAt(size_t i, double t) const {
    const rig::SimPart& part = rig.scene.parts[i];
    Pose pose = part.workbench_from_object;
    for (const rig::Carry& c : carries) {
      if (c.part != part.name) continue;
      if (t <= c.GripS()) return pose;
      const Pose up(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, c.lift_m));
      const Pose lifted = up * pose, above = up * c.to;
      double t0 = c.GripS();
      if (t < t0 + c.lift_s) return Between(pose, lifted, Phase(t, t0, c.lift_s));
      t0 += c.lift_s;
      if (t < t0 + c.move_s) return Between(lifted, above, Phase(t, t0, c.move_s));
      t0 += c.move_s;
      if (t < t0 + c.place_s) return Between(above, c.to, Phase(t, t0, c.place_s));
      pose = c.to;
    }
    return pose;
  }

  // The fingertip at time t: a carry's while it lasts, else the hand's own path.
  bool FingertipAt(double t, Eigen::Vector3d* tip) const {
    for (const rig::Carry& c : carries) {
      if (t < c.start_s || t > c.EndS()) continue;
      const int i = PartIndex(c.part);
      const std::vector<Eigen::Vector3d>& v = part_vertices[static_cast<size_t>(i)];
      const Eigen::Vector3d grip = GripPoint(v, PartPoseAt(static_cast<size_t>(i), c.GripS()));
      const Eigen::Vector3d above_grip = grip + Eigen::Vector3d(0, 0, 0.05);
      // Where the hand comes from and goes to: its own path, or above and in front of the part.
      Eigen::Vector3d from = grip + Eigen::Vector3d(0, -0.25, 0.25), to = from;
      if (rig.scene.FingertipAt(c.start_s, &from)) rig.scene.FingertipAt(c.EndS(), &to);
      const double approach = 0.7 * c.reach_s;
      if (t < c.start_s + approach) {
        *tip = Between(from, above_grip, Phase(t, c.start_s, approach));
      } else if (t < c.GripS()) {
        *tip = Between(above_grip, grip, Phase(t, c.start_s + approach, c.reach_s - approach));
      } else if (t <= c.ReleaseS()) {
        *tip = GripPoint(v, PartPoseAt(static_cast<size_t>(i), t));
      } else {
        const Eigen::Vector3d put = GripPoint(v, c.to), above_put = put + Eigen::Vector3d(0, 0, 0.05);
        const double up = 0.4 * c.retreat_s;
        *tip = t < c.ReleaseS() + up ? Between(put, above_put, Phase(t, c.ReleaseS(), up))
                                     : Between(above_put, to, Phase(t, c.ReleaseS() + up, c.retreat_s - up));
      }
      return true;
    }
    return rig.scene.FingertipAt(t, tip);
  }

  void Prepare(ViewCache& v, const PinholeCamera& k) {
    v.remap = BuildDistortionRemap(k, 1.0);
    v.target = std::make_unique<gfx::RenderTarget>(v.remap.canvas.width, v.remap.canvas.height, 1);
  }

  Scene SceneAt(double t) const {
    Scene scene;
    auto add = [&](const std::shared_ptr<const Mesh>& mesh,
                   const Pose& pose,
                   const Eigen::Vector3d& albedo,
                   double scale,
                   const std::string& name) {
      SceneObject o;
      o.name = name;
      o.mesh = mesh;
      o.workbench_from_object = pose;
      o.scale = scale;
      o.style.color = {
          static_cast<float>(albedo.x()), static_cast<float>(albedo.y()), static_cast<float>(albedo.z()), 1};
      o.style.use_vertex_colors = false;
      scene.objects.push_back(o);
    };
    const Eigen::Vector2d& c = rig.scene.bench_centre_m;
    add(bench, Pose(Eigen::Quaterniond::Identity(), {c.x(), c.y(), 0.0}), rig.scene.bench_albedo, 1.0, "bench");
    if (board) {
      // Printed on paper 0.3 mm thick: it lies just above whatever it rests on.
      const Pose lift({Eigen::Quaterniond::Identity()}, Eigen::Vector3d(0, 0, rig::Chessboard::kThicknessM));
      add(board, rig.scene.chessboard.workbench_from_board * lift, {1, 1, 1}, 1.0, "chessboard");
    }
    for (size_t i = 0; i < rig.scene.bins.size(); ++i) {
      const rig::SimBin& b = rig.scene.bins[i];
      add(bin_meshes[i], b.workbench_from_bin, b.albedo, 1.0, "bin " + b.name);
    }
    for (size_t i = 0; i < rig.scene.parts.size(); ++i) {
      const rig::SimPart& p = rig.scene.parts[i];
      add(part_meshes[i], PartPoseAt(i, t), p.albedo, p.scale, p.name);
    }
    Eigen::Vector3d tip;
    if (finger && FingertipAt(t, &tip)) {
      // The finger comes down from above, tilted towards where it comes from: the operator's
      // side (-y) turned by the azimuth. A finger of another radius is the mesh scaled.
      const double tilt = rig.scene.finger_tilt_deg * M_PI / 180.0, az = finger_azimuth_deg * M_PI / 180.0;
      const Eigen::Vector3d up(std::sin(tilt) * std::sin(az), -std::sin(tilt) * std::cos(az), std::cos(tilt));
      const Pose pose(Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), up), tip);
      add(finger, pose, {0.75, 0.58, 0.48}, finger_scale, "finger");
    }
    return scene;
  }

  const gfx::GpuMesh& Gpu(const Mesh* m) {
    auto& slot = gpu[m];
    if (!slot) slot = std::make_unique<gfx::GpuMesh>(*m);
    return *slot;
  }

  enum Passes { kPositionsOnly = 0, kNormals = 1, kAlbedo = 2 };  // positions always come
  // With `canvas_only`, positions are computed for those canvas pixels alone (the rest invalid).
  GBuffer Render(const Scene& scene,
                 ViewCache& v,
                 const Pose& workbench_from_device,
                 int passes,
                 const PixelRect* canvas_only = nullptr) {
    platform.MakeCurrent();
    GBuffer g;
    g.width = v.remap.canvas.width;
    g.height = v.remap.canvas.height;
    renderer.SetCamera(GlViewMatrix(workbench_from_device.Inverse()), GlProjectionMatrix(v.remap.canvas, kClip));
    auto draw = [&](gfx::RenderTarget& target, gfx::Output out) {
      target.BeginDraw({0, 0, 0, 0});
      for (const SceneObject& o : scene.objects) {
        gfx::DrawStyle style = o.style;
        style.output = out;
        Eigen::Matrix4d m = o.workbench_from_object.Matrix();
        m.topLeftCorner<3, 3>() *= o.scale;
        renderer.Draw(Gpu(o.mesh.get()), m, style);
      }
    };
    draw(*v.target, gfx::Output::kColor);
    if (passes & kAlbedo) g.albedo = v.target->Read();
    const std::vector<float> depth = v.target->ReadDepth();
    g.position.assign(depth.size() * 4, 0.0f);
    const double n = kClip.near_m, f = kClip.far_m;
    const Eigen::Matrix3d r = workbench_from_device.RotationMatrix();
    const Eigen::Vector3d& t = workbench_from_device.translation();
    const PixelRect all{0, 0, g.width, g.height};
    const PixelRect& c = canvas_only ? *canvas_only : all;
    for (int y = c.y0; y < c.y1; ++y) {
      for (int x = c.x0; x < c.x1; ++x) {
        const size_t i = static_cast<size_t>(y) * g.width + x;
        if (depth[i] >= 1.0f) continue;
        const double z = 2 * f * n / (f + n - (2.0 * depth[i] - 1) * (f - n));
        const Eigen::Vector2d ray = v.remap.canvas.NormalizedFromPixel({x, y});
        const Eigen::Vector3d p = r * Eigen::Vector3d(ray.x() * z, ray.y() * z, z) + t;
        float* out = &g.position[i * 4];
        out[0] = static_cast<float>(p.x()), out[1] = static_cast<float>(p.y()), out[2] = static_cast<float>(p.z());
        out[3] = 1.0f;
      }
    }
    if (passes & kNormals) {
      draw(*v.target, gfx::Output::kWorkbenchNormal);
      g.normal = v.target->Read();
    }
    return g;
  }

  // The G-buffer at output pixel i: bilinear where the four canvas pixels are valid and on one
  // surface (within 5 mm), else the nearest.
  static Sample At(const GBuffer& g, const DistortionRemap& remap, size_t i) {
    Sample s;
    const float cu = remap.map[2 * i], cv = remap.map[2 * i + 1];
    if (cu < -1e8f) return s;
    const int x0 = static_cast<int>(std::floor(cu)), y0 = static_cast<int>(std::floor(cv));
    const float fx = cu - x0, fy = cv - y0;
    auto vec = [&](const std::vector<float>& buf, int x, int y) -> Eigen::Vector3d {
      const float* p = &buf[(static_cast<size_t>(y) * g.width + x) * 4];
      return Eigen::Vector3d(p[0], p[1], p[2]);
    };
    auto albedo = [&](int x, int y) -> Eigen::Vector3d {
      const uint8_t* a = g.albedo.at(x, y);
      return Eigen::Vector3d(a[0], a[1], a[2]) / 255.0;
    };
    auto normal = [&](int x, int y) -> Eigen::Vector3d {
      const uint8_t* a = g.normal.at(x, y);
      return Eigen::Vector3d(a[0], a[1], a[2]) / 127.5 - Eigen::Vector3d::Ones();
    };
    const bool inside = x0 >= 0 && y0 >= 0 && x0 + 1 < g.width && y0 + 1 < g.height;
    if (inside && g.Valid(x0, y0) && g.Valid(x0 + 1, y0) && g.Valid(x0, y0 + 1) && g.Valid(x0 + 1, y0 + 1)) {
      const Eigen::Vector3d p00 = vec(g.position, x0, y0), p10 = vec(g.position, x0 + 1, y0);
      const Eigen::Vector3d p01 = vec(g.position, x0, y0 + 1), p11 = vec(g.position, x0 + 1, y0 + 1);
      const double spread = std::max({(p00 - p11).norm(), (p10 - p01).norm()});
      if (spread < 0.005) {
        // The return type must be a vector, not Eigen's expression of temporaries (dangling).
        auto lerp = [&](auto&& at) -> Eigen::Vector3d {
          return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
                 fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
        };
        s.valid = true;
        s.p = lerp([&](int x, int y) { return vec(g.position, x, y); });
        if (!g.normal.empty()) s.n = lerp(normal).normalized();
        if (!g.albedo.empty()) s.albedo = lerp([&](int x, int y) { return albedo(x, y); });
        return s;
      }
    }
    const int xn = static_cast<int>(std::lround(cu)), yn = static_cast<int>(std::lround(cv));
    if (xn < 0 || yn < 0 || xn >= g.width || yn >= g.height || !g.Valid(xn, yn)) return s;
    s.valid = true;
    s.p = vec(g.position, xn, yn);
    if (!g.normal.empty()) s.n = normal(xn, yn).normalized();
    if (!g.albedo.empty()) s.albedo = albedo(xn, yn);
    return s;
  }
};

Simulator::Simulator(const rig::Rig& rig, gfx::Platform& platform)
    : impl_(std::make_unique<Impl>(TwinTruth(rig), platform)) {
  impl_->stated_camera_k = rig.camera.intrinsics;
  impl_->stated_depth_k = impl_->rig.scene.design.depth.intrinsics;  // the design TwinTruth started from
}
Simulator::~Simulator() = default;
const rig::Rig& Simulator::rig() const { return impl_->rig; }
Scene Simulator::SceneAt(double t) const { return impl_->SceneAt(t); }

void Simulator::SetPartPose(const std::string& name, const Pose& pose) {
  for (auto& p : impl_->rig.scene.parts) {
    if (p.name == name) {
      p.workbench_from_object = pose;
      return;
    }
  }
  SAR_CHECK_MSG(false, "no part named " << name);
}

Pose Simulator::PartPose(const std::string& name) const {
  for (const auto& p : impl_->rig.scene.parts)
    if (p.name == name) return p.workbench_from_object;
  SAR_CHECK_MSG(false, "no part named " << name);
  return {};
}

void Simulator::SetDepthSensorPose(const Pose& workbench_from_depth) {
  impl_->rig.depth.workbench_from_device = workbench_from_depth;
  impl_->depth_key.clear();  // the cached true depth was seen from elsewhere
}

void Simulator::SetCameraPose(const Pose& workbench_from_camera) {
  impl_->rig.camera.workbench_from_device = workbench_from_camera;
}

void Simulator::SetChessboardPose(const Pose& pose) {
  SAR_CHECK_MSG(impl_->board, "the rig has no chessboard");
  impl_->rig.scene.chessboard.workbench_from_board = pose;
}

// Light transport of one scene state, seen by the camera: what does not depend on the image the
// projector shows. Computed once for a sequence of projector images (gray-code capture).
struct Simulator::Transport {
  int width = 0, height = 0;
  std::vector<float> albedo;        // 3 per pixel
  std::vector<float> projector_uv;  // 2 per pixel, NaN where no projector light arrives
  std::vector<float> gain;          // brightness x cos(incidence) / distance^2
  std::vector<float> spread;        // half-width of the box of projector pixels whose light arrives
  std::vector<uint8_t> surface;
};

namespace {

// A projector image in linear light as a summed-area table. Each projector pixel lights a
// square one pixel wide; the light at a surface point is the mean over a box of half-width r
// about its projector coordinates: r = 0.5 is bilinear interpolation, a larger r the lens's
// blur circle. Exact for the piecewise-constant image, whatever r, at four lookups per channel.
class LightTable {
 public:
  LightTable(const Image& image, const float (&lut)[256]) : w_(image.width), h_(image.height) {
    grey_ = true;
    for (size_t i = 0; i < image.rgba.size() && grey_; i += 4)
      grey_ = image.rgba[i] == image.rgba[i + 1] && image.rgba[i] == image.rgba[i + 2];
    channels_ = grey_ ? 1 : 3;
    sat_.assign(static_cast<size_t>(w_ + 1) * (h_ + 1) * channels_, 0.0);
    for (int y = 0; y < h_; ++y) {
      for (int c = 0; c < channels_; ++c) {
        double row = 0;
        for (int x = 0; x < w_; ++x) {
          row += lut[image.at(x, y)[c]];
          Cell(x + 1, y + 1)[c] = Cell(x + 1, y)[c] + row;
        }
      }
    }
  }
  // The mean light (channels: r, g, b) over [u - r, u + r] x [v - r, v + r], pixel centres at
  // integers; what lies outside the image is dark.
  void Mean(double u, double v, double r, float* out) const {
    const Corner c00 = At(u - r + 0.5, v - r + 0.5), c10 = At(u + r + 0.5, v - r + 0.5);
    const Corner c01 = At(u - r + 0.5, v + r + 0.5), c11 = At(u + r + 0.5, v + r + 0.5);
    const double inv_area = 1 / (4 * r * r);
    for (int c = 0; c < channels_; ++c) {
      out[c] =
          static_cast<float>((Integral(c11, c) - Integral(c01, c) - Integral(c10, c) + Integral(c00, c)) * inv_area);
    }
    if (grey_) out[1] = out[2] = out[0];
  }

 private:
  // A point in pixel-edge coordinates: its cell and the bilinear weights there.
  struct Corner {
    size_t cell;
    double fx, fy;
  };
  double* Cell(int x, int y) { return &sat_[(static_cast<size_t>(y) * (w_ + 1) + x) * channels_]; }
  Corner At(double x, double y) const {
    x = std::clamp(x, 0.0, static_cast<double>(w_));
    y = std::clamp(y, 0.0, static_cast<double>(h_));
    const int ix = std::min(static_cast<int>(x), w_ - 1), iy = std::min(static_cast<int>(y), h_ - 1);
    return {(static_cast<size_t>(iy) * (w_ + 1) + ix) * channels_, x - ix, y - iy};
  }
  // The integral of the image from its corner to the point: bilinear in the table.
  double Integral(const Corner& p, int c) const {
    const double* a = &sat_[p.cell + c];
    const size_t row = static_cast<size_t>(w_ + 1) * channels_;
    return (1 - p.fy) * ((1 - p.fx) * a[0] + p.fx * a[channels_]) +
           p.fy * ((1 - p.fx) * a[row] + p.fx * a[row + channels_]);
  }

  int w_, h_, channels_ = 3;
  bool grey_ = false;
  std::vector<double> sat_;
};

}  // namespace

Simulator::Transport Simulator::PrepareTransport(double t) {
  Impl& s = *impl_;
  const rig::CameraDevice& cam = s.rig.camera;
  const rig::ProjectorDevice& proj = s.rig.projector;
  const PinholeCamera& pk = proj.intrinsics;
  const Scene scene = s.SceneAt(t);
  const GBuffer g = s.Render(scene, s.camera_view, cam.workbench_from_device, Impl::kNormals | Impl::kAlbedo);
  // Positions seen from the projector: the shadow map.
  const GBuffer shadow = s.Render(scene, s.projector_view, proj.workbench_from_device, Impl::kPositionsOnly);
  const Pose projector_from_workbench = proj.workbench_from_device.Inverse();
  const Eigen::Vector3d projector_centre = proj.workbench_from_device.translation();
  auto shadowed = [&](const Eigen::Vector3d& q) {  // q: point in the projector frame
    const Eigen::Vector2d c = s.projector_view.remap.canvas.PixelFromNormalized(q.head<2>() / q.z());
    const int x = static_cast<int>(std::lround(c.x())), y = static_cast<int>(std::lround(c.y()));
    if (x < 0 || y < 0 || x >= shadow.width || y >= shadow.height || !shadow.Valid(x, y)) return false;
    const float* p = &shadow.position[(static_cast<size_t>(y) * shadow.width + x) * 4];
    const double z_first = (projector_from_workbench * Eigen::Vector3d(p[0], p[1], p[2])).z();
    return q.z() > z_first + 0.002 + 0.002 * q.z();
  };
  Transport tr;
  tr.width = cam.intrinsics.width;
  tr.height = cam.intrinsics.height;
  const size_t n = static_cast<size_t>(tr.width) * tr.height;
  tr.albedo.assign(n * 3, 0.0f);
  tr.projector_uv.assign(n * 2, kNaN);
  tr.gain.assign(n, 0.0f);
  tr.spread.assign(n, 0.5f);
  tr.surface.assign(n, 0);
  // The projector's blur circle (thin lens): fx x aperture x |1/focus - 1/z| pixels across. A box
  // of the same variance, convolved with the pixel's own square, has this half-width.
  const auto spread = [&](double z) {
    if (proj.focus_m <= 0 || proj.aperture_m <= 0) return 0.5;
    const double d = pk.fx * proj.aperture_m * std::abs(1 / proj.focus_m - 1 / z);
    return std::sqrt(0.25 + 3.0 / 16.0 * d * d);
  };
  for (size_t i = 0; i < n; ++i) {
    const Sample smp = Impl::At(g, s.camera_view.remap, i);
    if (!smp.valid) continue;
    tr.surface[i] = 1;
    for (int c = 0; c < 3; ++c) tr.albedo[i * 3 + c] = static_cast<float>(smp.albedo[c]);
    const Eigen::Vector3d q = projector_from_workbench * smp.p;
    const Eigen::Vector3d to_projector = projector_centre - smp.p;
    const double d2 = to_projector.squaredNorm();
    const double cos_incidence = smp.n.dot(to_projector) / std::sqrt(d2);
    if (q.z() <= 0.01 || cos_incidence <= 0) continue;
    const Eigen::Vector2d px = pk.Project(q);
    if (!pk.InImage(px) || shadowed(q)) continue;
    tr.gain[i] = static_cast<float>(proj.brightness * cos_incidence / d2);
    tr.spread[i] = static_cast<float>(spread(q.z()));
    tr.projector_uv[2 * i] = static_cast<float>(px.x());
    tr.projector_uv[2 * i + 1] = static_cast<float>(px.y());
  }
  return tr;
}

CameraShot Simulator::Shade(const Transport& tr, const Image& projector_image, double t, uint64_t frame_index) const {
  const Impl& s = *impl_;
  const rig::CameraDevice& cam = s.rig.camera;
  const rig::ProjectorDevice& proj = s.rig.projector;
  const PinholeCamera& pk = proj.intrinsics;
  const bool projector_on = !projector_image.empty();
  SAR_CHECK_MSG(!projector_on || (projector_image.width == pk.width && projector_image.height == pk.height),
                "projector image is " << projector_image.width << "x" << projector_image.height << ", the projector "
                                      << pk.width << "x" << pk.height);
  // Projector pixel values to linear light, once: a black pixel still gives its black level.
  float lut[256];
  for (int i = 0; i < 256; ++i)
    lut[i] = static_cast<float>(proj.black_level + (1 - proj.black_level) * std::pow(i / 255.0, proj.gamma));
  const int w = tr.width, h = tr.height;
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<float> linear(n * 3, 0.0f);
  const float scale = static_cast<float>(cam.exposure * cam.gain), ambient = static_cast<float>(s.rig.scene.ambient);
  std::optional<LightTable> light;
  if (projector_on) light.emplace(projector_image, lut);
  // Vignetting: the light falls off with the squared distance from the image centre.
  const double cx = (w - 1) / 2.0, cy = (h - 1) / 2.0, corner2 = cx * cx + cy * cy;
  for (size_t i = 0; i < n; ++i) {
    if (!tr.surface[i]) continue;
    float e[3] = {ambient, ambient, ambient};
    if (light && tr.gain[i] > 0) {
      float l[3];
      light->Mean(tr.projector_uv[2 * i], tr.projector_uv[2 * i + 1], tr.spread[i], l);
      for (int k = 0; k < 3; ++k) e[k] += tr.gain[i] * l[k];
    }
    float v = scale;
    if (cam.vignetting > 0) {
      const double x = static_cast<double>(i % w) - cx, y = static_cast<double>(i / w) - cy;
      v *= static_cast<float>(1 - cam.vignetting * (x * x + y * y) / corner2);
    }
    for (int k = 0; k < 3; ++k) linear[i * 3 + k] = v * tr.albedo[i * 3 + k] * e[k];
  }
  Blur(linear, w, h, cam.blur_px);

  GaussianNoise normal(s.rig.seed * 0x9E3779B97F4A7C15ull + frame_index * 2 + 1);
  // Gamma encoding through a table of 4096 linear steps (far finer than the 256 output levels).
  constexpr int kLevels = 4096;
  std::vector<uint8_t> encode(kLevels + 1);
  for (int i = 0; i <= kLevels; ++i) {
    encode[i] = static_cast<uint8_t>(std::lround(255.0 * std::pow(static_cast<double>(i) / kLevels, 1.0 / cam.gamma)));
  }
  const float shot2 = static_cast<float>(cam.shot_noise * cam.shot_noise);
  const float read2 = static_cast<float>(cam.read_noise * cam.read_noise);
  CameraShot shot;
  shot.frame.index = frame_index;
  shot.frame.timestamp_s = t;
  shot.frame.intrinsics = s.stated_camera_k;
  shot.frame.image = Image(w, h);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      float v = std::clamp(linear[i * 3 + c], 0.0f, 1.0f);
      // Shot noise (variance proportional to the signal) and read noise, as one Gaussian.
      v += std::sqrt(shot2 * v + read2) * normal();
      v = std::clamp(v, 0.0f, 1.0f);
      shot.frame.image.rgba[i * 4 + c] = encode[static_cast<int>(v * kLevels + 0.5f)];
    }
    shot.frame.image.rgba[i * 4 + 3] = 255;
  }
  shot.surface = tr.surface;
  if (projector_on)
    shot.projector_uv = tr.projector_uv;
  else
    shot.projector_uv.assign(n * 2, kNaN);
  return shot;
}

CameraShot Simulator::RenderCamera(const Image& projector_image, double t, uint64_t frame_index) {
  return Shade(PrepareTransport(t), projector_image, t, frame_index);
}

std::vector<Image> Simulator::RenderCameraSequence(const std::vector<Image>& projector_images,
                                                   double t,
                                                   uint64_t first_frame_index) {
  const Transport tr = PrepareTransport(t);
  std::vector<Image> out;
  out.reserve(projector_images.size());
  for (size_t i = 0; i < projector_images.size(); ++i) {
    out.push_back(Shade(tr, projector_images[i], t, first_frame_index + i).frame.image);
  }
  return out;
}

Image Simulator::RenderDepthInfrared(double t, uint64_t frame_index) {
  Impl& s = *impl_;
  const PinholeCamera& k = s.rig.depth.intrinsics;
  const GBuffer g = s.Render(s.SceneAt(t), s.depth_view, s.rig.depth.workbench_from_device, Impl::kAlbedo);
  GaussianNoise normal(s.rig.seed * 0xA24BAED4963EE407ull + frame_index * 2 + 1);
  Image ir(k.width, k.height);
  for (size_t i = 0; i < static_cast<size_t>(k.width) * k.height; ++i) {
    const Sample smp = Impl::At(g, s.depth_view.remap, i);
    // IR reflectance taken as the visible albedo's mean; a flood light, a linear 8-bit camera.
    const double v = smp.valid ? 0.85 * smp.albedo.mean() : 0.0;
    const double noisy = std::clamp(v + 0.01 * normal(), 0.0, 1.0);
    uint8_t* p = &ir.rgba[i * 4];
    p[0] = p[1] = p[2] = static_cast<uint8_t>(std::lround(255 * noisy));
    p[3] = 255;
  }
  return ir;
}

namespace {

// What a scene's geometry depends on: a scene that has not moved need not be rendered again.
std::string GeometryKey(const Scene& scene) {
  std::ostringstream os;
  for (const SceneObject& o : scene.objects) {
    os << o.name << ':' << o.visible << ':' << o.scale << ':'
       << o.workbench_from_object.Matrix().format(Eigen::IOFormat(17)) << ';';
  }
  return os.str();
}

// A surface point seen by the depth sensor (workbench frame), for the multipath.
struct Surfel {
  Eigen::Vector3f p, n;
  float albedo = 0;  ///< diffuse; 0: no reading here
  float range = 0;   ///< from the sensor, metres
  float direct = 0;  ///< the sensor's light on it: cos(incidence) / range^2
};

// Time of flight's multipath (docs/rig.md): the sensor's light also reaches a point by way of
// other surfaces that face it (the bench beside a part's wall, a pocket's sides); it arrives
// later, and the phase of the sum reads the point farther away. One Lambertian bounce from every
// surface the sensor lights within 40 px (one sample per 5 x 5 pixels), with no occlusion
// between the two points; flat surfaces light nothing on themselves. For a sensor beside its
// light, what it lights is what it sees, so the depth image holds every first bounce nearby.
// Returns the depth (z) error per pixel, metres.
std::vector<float> MultipathError(const std::vector<Surfel>& sf,
                                  const std::vector<double>& z,
                                  const PinholeCamera& k,
                                  const rig::DepthDevice& dev) {
  const int w = k.width, h = k.height;
  constexpr int kStride = 5, kRadius = 40;
  const int gw = (w + kStride - 1) / kStride, gh = (h + kStride - 1) / kStride;
  // Each sample's light sent on: albedo / pi x its pixels' solid angle (irradiance x area is the
  // solid angle, whatever the range and incidence).
  const float solid_angle = static_cast<float>(kStride * kStride / (k.fx * k.fy));
  struct Source {
    Eigen::Vector3f p, n;
    float weight = 0, range = 0;
  };
  std::vector<Source> src(static_cast<size_t>(gw) * gh);
  for (int gy = 0; gy < gh; ++gy) {
    for (int gx = 0; gx < gw; ++gx) {
      const int sx = std::min(gx * kStride + kStride / 2, w - 1), sy = std::min(gy * kStride + kStride / 2, h - 1);
      const size_t i = static_cast<size_t>(sy) * w + sx;  // the middle of its block
      if (z[i] <= 0 || sf[i].albedo <= 0) continue;
      src[static_cast<size_t>(gy) * gw + gx] = {
          sf[i].p, sf[i].n, static_cast<float>(dev.multipath * sf[i].albedo / M_PI) * solid_angle, sf[i].range};
    }
  }
  const double per_m = 2 * M_PI * dev.modulation_mhz * 1e6 / 299792458.0;  // phase per metre of path
  std::vector<float> out(z.size(), 0.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const Surfel& a = sf[i];
      if (z[i] <= 0 || a.albedo <= 0) continue;
      double re = a.direct, im = 0;
      const int gx0 = std::max(0, (x - kRadius) / kStride), gx1 = std::min(gw - 1, (x + kRadius) / kStride);
      const int gy0 = std::max(0, (y - kRadius) / kStride), gy1 = std::min(gh - 1, (y + kRadius) / kStride);
      for (int gy = gy0; gy <= gy1; ++gy) {
        for (int gx = gx0; gx <= gx1; ++gx) {
          const Source& b = src[static_cast<size_t>(gy) * gw + gx];
          if (b.weight <= 0) continue;
          const Eigen::Vector3f v = b.p - a.p;
          const float d2 = v.squaredNorm();
          if (d2 < 1e-6f) continue;
          const float d = std::sqrt(d2);
          const float ca = a.n.dot(v) / d, cb = -b.n.dot(v) / d;
          if (ca <= 0 || cb <= 0) continue;
          const double e = b.weight * ca * cb / d2;
          const double path = b.range + d - a.range;  // longer than the direct path
          re += e * std::cos(per_m * path), im += e * std::sin(per_m * path);
        }
      }
      if (im == 0) continue;
      // The phase of the sum, as a distance (half the path), then along the ray as depth.
      out[i] = static_cast<float>(std::atan2(im, re) / per_m / 2 * z[i] / a.range);
    }
  }
  return out;
}

}  // namespace

void Simulator::SetFinger(double radius_m, double tilt_deg, double azimuth_deg) {
  SAR_CHECK_MSG(radius_m > 0 && tilt_deg >= 0 && tilt_deg < 90, "finger radius " << radius_m << ", tilt " << tilt_deg);
  impl_->finger_scale = radius_m / impl_->rig.scene.finger_radius_m;
  impl_->rig.scene.finger_tilt_deg = tilt_deg;
  impl_->finger_azimuth_deg = azimuth_deg;
}

void Simulator::SetHand(std::vector<rig::HandKeyframe> keyframes) { impl_->rig.scene.hand = std::move(keyframes); }

void Simulator::Play(const rig::OperatorScript& script) {
  std::vector<rig::Carry> carries = script.carries;
  std::stable_sort(
      carries.begin(), carries.end(), [](const rig::Carry& a, const rig::Carry& b) { return a.start_s < b.start_s; });
  for (size_t k = 0; k < carries.size(); ++k) {
    const rig::Carry& c = carries[k];
    if (impl_->PartIndex(c.part) < 0)
      throw InputError({"operator script", 0, 0, "carries"},
                       "the operator's script carries '" + c.part + "', which the twin does not have");
    if (!(c.reach_s >= 0 && c.lift_s >= 0 && c.move_s >= 0 && c.place_s >= 0 && c.retreat_s >= 0 && c.lift_m >= 0))
      throw InputError({"operator script", 0, 0, "carries"},
                       "the operator's carry of '" + c.part + "' at " + std::to_string(c.start_s) +
                           " s has a negative duration or lift");
    if (k > 0 && c.start_s < carries[k - 1].EndS())
      throw InputError({"operator script", 0, 0, "carries"},
                       "the operator's carry of '" + c.part + "' at " + std::to_string(c.start_s) +
                           " s starts before the one of '" + carries[k - 1].part + "' ends");
  }
  // Carries back: to where the part was when its last carry took it.
  std::map<std::string, Pose> at, before;
  for (const rig::SimPart& p : impl_->rig.scene.parts) at[p.name] = p.workbench_from_object;
  for (rig::Carry& c : carries) {
    if (c.back) {
      if (!before.count(c.part))
        throw InputError({"operator script", 0, 0, "carries"},
                         "the operator's carry of '" + c.part + "' back at " + std::to_string(c.start_s) +
                             " s comes before any carry of it");
      c.to = before.at(c.part);
    }
    before[c.part] = at[c.part];
    at[c.part] = c.to;
  }
  impl_->rig.scene.hand = script.hand;
  impl_->carries = std::move(carries);
}

Pose Simulator::PartPoseAt(const std::string& name, double t_s) const {
  const int i = impl_->PartIndex(name);
  SAR_CHECK_MSG(i >= 0, "no part named " << name);
  return impl_->PartPoseAt(static_cast<size_t>(i), t_s);
}

std::optional<Eigen::Vector3d> Simulator::FingertipAt(double t_s) const {
  Eigen::Vector3d tip;
  if (!impl_->FingertipAt(t_s, &tip)) return std::nullopt;
  return tip;
}

DepthFrame Simulator::RenderDepth(double t, uint64_t frame_index, const PixelRect* only) {
  Impl& s = *impl_;
  const rig::DepthDevice& dev = s.rig.depth;
  const PinholeCamera& k = dev.intrinsics;
  const int w = k.width, h = k.height;
  const Scene scene = s.SceneAt(t);
  std::string key = GeometryKey(scene);
  if (only)
    key += "only:" + std::to_string(only->x0) + "," + std::to_string(only->y0) + "," + std::to_string(only->x1) + "," +
           std::to_string(only->y1);
  if (key != s.depth_key) {
    s.depth_key = key;
    DepthTruth(scene, only);
  }
  const std::vector<double>& z = s.depth_z;
  const std::vector<uint8_t>& edge = s.depth_edge;
  GaussianNoise normal(s.rig.seed * 0xD1B54A32D192ED03ull + frame_index * 2 + 1);
  DepthFrame f;
  f.index = frame_index;
  f.timestamp_s = t;
  f.intrinsics = s.stated_depth_k;
  f.width = w;
  f.height = h;
  f.depth_mm.assign(z.size(), 0);
  const double fb = k.fx * dev.baseline_m;
  const int x0 = only ? std::clamp(only->x0, 0, w) : 0, x1 = only ? std::clamp(only->x1, 0, w) : w;
  const int y0 = only ? std::clamp(only->y0, 0, h) : 0, y1 = only ? std::clamp(only->y1, 0, h) : h;
  // Structured light: part of the noise correlated over the matcher's window, a fixed warp.
  std::vector<float> correlated;
  if (dev.correlated_fraction > 0 && dev.correlation_px > 1) {
    GaussianNoise field_noise(s.rig.seed * 0x94D049BB133111EBull + frame_index * 2 + 1);
    correlated = CorrelatedField(w, h, {x0, y0, x1, y1}, dev.correlation_px, field_noise);
  }
  const double c_share = correlated.empty() ? 0.0 : std::sqrt(dev.correlated_fraction);
  const double i_share = correlated.empty() ? 1.0 : std::sqrt(1 - dev.correlated_fraction);
  if (dev.warp_m_at_1m > 0 && s.warp_px.empty()) s.warp_px = WarpField(w, h, dev.warp_m_at_1m * fb, s.rig.seed);
  GaussianNoise mix_noise(s.rig.seed * 0xBF58476D1CE4E5B9ull + frame_index * 2 + 1);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      // Lateral noise: the reading comes from a slightly displaced pixel.
      const int sx = std::clamp(static_cast<int>(std::lround(x + dev.lateral_noise_px * normal())), 0, w - 1);
      const int sy = std::clamp(static_cast<int>(std::lround(y + dev.lateral_noise_px * normal())), 0, h - 1);
      const size_t si = static_cast<size_t>(sy) * w + sx;
      double zt = z[si];
      double noise = normal();
      if (!correlated.empty()) noise = i_share * noise + c_share * correlated[static_cast<size_t>(y) * w + x];
      if (zt <= 0) continue;
      if (edge[si]) {
        // Mixed pixels: the matcher's window straddles the jump and reads in between.
        if (s.depth_far.empty() || s.depth_far[si] <= 0) continue;
        const double u = 0.5 + 0.5 * std::erf(mix_noise() / std::sqrt(2.0));  // uniform in (0, 1)
        if (u >= dev.mixed_pixel_fraction) continue;
        const double v = 0.5 + 0.5 * std::erf(mix_noise() / std::sqrt(2.0));
        zt += v * (s.depth_far[si] - zt);
      }
      if (!s.warp_px.empty()) zt = fb / (fb / zt + s.warp_px[si]);  // a disparity offset: ~ z^2 in depth
      if (!s.depth_multipath.empty()) zt += s.depth_multipath[si];
      if (dev.wiggle_m > 0) {
        // Wiggling: the modulation is not a pure sine, and its third harmonic leaves a distance
        // error periodic in the distance with a quarter of the unambiguous range as its period.
        const double ux = (sx - k.cx) / k.fx, uy = (sy - k.cy) / k.fy, ray = std::sqrt(1 + ux * ux + uy * uy);
        const double period = 299792458.0 / (8 * dev.modulation_mhz * 1e6);
        zt += dev.wiggle_m * std::sin(2 * M_PI * zt * ray / period) / ray;
      }
      // Axial noise, sized so that with the disparity quantisation the total is sigma(z); a time-of-
      // flight reading's grows as the light it gets back falls (its shot noise).
      double sigma = dev.AxialSigma(zt);
      if (dev.tof_noise_m > 0 && !s.depth_return.empty()) {
        const double shot = dev.tof_noise_m / std::sqrt(std::max<double>(s.depth_return[si], 1e-6));
        sigma = std::sqrt(sigma * sigma + shot * shot);
      }
      const double q = dev.disparity_step_px > 0 ? zt * zt * dev.disparity_step_px / fb : 0.0;
      const double pre = std::sqrt(std::max(sigma * sigma - q * q / 12.0, 0.0));
      double zn = zt + pre * noise;
      if (dev.disparity_step_px > 0 && zn > 0) {
        const double d = std::round(fb / zn / dev.disparity_step_px) * dev.disparity_step_px;
        zn = d > 0 ? fb / d : 0;
      }
      if (zn < dev.min_range_m || zn > dev.max_range_m) continue;
      f.depth_mm[static_cast<size_t>(y) * w + x] = static_cast<uint16_t>(std::lround(zn * 1000.0));
    }
  }
  return f;
}

void Simulator::DepthTruth(const Scene& scene, const PixelRect* only) {
  Impl& s = *impl_;
  const rig::DepthDevice& dev = s.rig.depth;
  const PinholeCamera& k = dev.intrinsics;
  const int w = k.width, h = k.height;
  // The pixels whose truth is worked out: `only`, grown by what reaches into it (a reading's
  // lateral displacement, the edge test's neighbours; multipath's window).
  PixelRect r{0, 0, w, h};
  if (only) {
    const int grow = dev.multipath > 0 ? 48 : 8;
    r = {std::max(only->x0 - grow, 0),
         std::max(only->y0 - grow, 0),
         std::min(only->x1 + grow, w),
         std::min(only->y1 + grow, h)};
  }
  // The canvas pixels those sample (the remap's bounding box, a pixel more for the bilinear taps).
  PixelRect canvas{0, 0, s.depth_view.remap.canvas.width, s.depth_view.remap.canvas.height};
  if (only) {
    int cx0 = canvas.x1, cy0 = canvas.y1, cx1 = 0, cy1 = 0;
    for (int y = r.y0; y < r.y1; ++y) {
      for (int x = r.x0; x < r.x1; ++x) {
        const size_t i = static_cast<size_t>(y) * w + x;
        const float cu = s.depth_view.remap.map[2 * i], cv = s.depth_view.remap.map[2 * i + 1];
        if (cu < -1e8f) continue;
        const int u = static_cast<int>(std::floor(cu)), v = static_cast<int>(std::floor(cv));
        cx0 = std::min(cx0, u - 1);
        cy0 = std::min(cy0, v - 1);
        cx1 = std::max(cx1, u + 3);
        cy1 = std::max(cy1, v + 3);
      }
    }
    canvas = {std::max(cx0, 0), std::max(cy0, 0), std::min(cx1, canvas.x1), std::min(cy1, canvas.y1)};
  }
  // The light a surface returns matters for dark and specular surfaces and for time of flight.
  const bool materials = dev.min_return > 0 || dev.tof_noise_m > 0 || dev.multipath > 0;
  const GBuffer g = s.Render(
      scene, s.depth_view, dev.workbench_from_device, Impl::kNormals | (materials ? Impl::kAlbedo : 0), &canvas);
  // Each surface's specular share, drawn as its colour (only when a part has one).
  GBuffer specular;
  if (materials && std::any_of(s.rig.scene.parts.begin(), s.rig.scene.parts.end(), [](const rig::SimPart& p) {
        return p.specular > 0;
      })) {
    Scene shares = scene;
    for (SceneObject& o : shares.objects) {
      double share = 0;
      for (const rig::SimPart& p : s.rig.scene.parts)
        if (p.name == o.name) share = p.specular;
      o.style.color = {static_cast<float>(share), static_cast<float>(share), static_cast<float>(share), 1};
      o.style.use_textures = false;
    }
    specular = s.Render(shares, s.depth_view, dev.workbench_from_device, Impl::kAlbedo, &canvas);
  }
  const double cos_lobe = std::cos(dev.specular_lobe_deg * M_PI / 180.0);
  const Pose sensor_from_workbench = dev.workbench_from_device.Inverse();
  const Eigen::Vector3d centre = dev.workbench_from_device.translation();
  const double cos_max = std::cos(dev.max_incidence_deg * M_PI / 180.0);

  // The emitter's view, when its shadow counts: a surface it cannot light gives no reading.
  GBuffer lit;
  const Pose workbench_from_emitter =
      dev.workbench_from_device * Pose(Eigen::Quaterniond::Identity(), dev.emitter_in_device_m);
  const Pose emitter_from_workbench = workbench_from_emitter.Inverse();
  if (dev.ir_shadow) lit = s.Render(scene, s.emitter_view, workbench_from_emitter, Impl::kPositionsOnly);
  auto in_emitter_shadow = [&](const Eigen::Vector3d& p) {  // p: workbench frame
    const Eigen::Vector3d q = emitter_from_workbench * p;
    if (q.z() <= 0) return true;
    const Eigen::Vector2d c = s.emitter_view.remap.canvas.PixelFromNormalized(q.head<2>() / q.z());
    const int x = static_cast<int>(std::lround(c.x())), y = static_cast<int>(std::lround(c.y()));
    if (x < 0 || y < 0 || x >= lit.width || y >= lit.height) return true;
    if (!lit.Valid(x, y)) return false;
    const float* f = &lit.position[(static_cast<size_t>(y) * lit.width + x) * 4];
    const double z_first = (emitter_from_workbench * Eigen::Vector3d(f[0], f[1], f[2])).z();
    return q.z() > z_first + 0.002 + 0.002 * q.z();
  };

  // True depth (0: nothing, a surface seen too obliquely, or one the emitter does not light).
  std::vector<double>& z = s.depth_z;
  z.assign(static_cast<size_t>(w) * h, 0.0);
  s.depth_return.assign(materials ? z.size() : 0, 0.0f);
  // For the multipath: each pixel's surface point, normal and diffuse albedo (workbench frame).
  std::vector<Surfel> surfels(dev.multipath > 0 ? z.size() : 0);
  for (size_t i = 0; i < z.size(); ++i) {
    const int px = static_cast<int>(i % static_cast<size_t>(w)), py = static_cast<int>(i / static_cast<size_t>(w));
    if (px < r.x0 || px >= r.x1 || py < r.y0 || py >= r.y1) continue;
    const Sample smp = Impl::At(g, s.depth_view.remap, i);
    if (!smp.valid) continue;
    const Eigen::Vector3d to_sensor = centre - smp.p;
    const double range = to_sensor.norm(), cos_in = std::abs(smp.n.dot(to_sensor / range));
    if (cos_in < cos_max) continue;
    if (dev.ir_shadow && in_emitter_shadow(smp.p)) continue;
    if (materials) {
      // Its IR albedo (the visible one's mean; a flat spectrum), less the specular share, which a
      // surface facing the sensor sends straight back into it: saturated, no reading.
      const double share = specular.width > 0 ? Impl::At(specular, s.depth_view.remap, i).albedo.x() : 0.0;
      if (share > 0.02 && cos_in > cos_lobe) continue;
      const double diffuse = smp.albedo.mean() * (1 - share);
      const double back = diffuse * cos_in / (range * range);  // Lambert, lit from the sensor
      if (back < dev.min_return) continue;
      s.depth_return[i] = static_cast<float>(back);
      if (!surfels.empty()) {
        surfels[i] = {smp.p.cast<float>(),
                      smp.n.cast<float>(),
                      static_cast<float>(diffuse),
                      static_cast<float>(range),
                      static_cast<float>(cos_in / (range * range))};
      }
    }
    z[i] = (sensor_from_workbench * smp.p).z();
  }
  s.depth_multipath = surfels.empty() ? std::vector<float>() : MultipathError(surfels, z, k, dev);
  // Depth discontinuities: the projector-camera pair of a structured-light sensor loses them
  // (or, for mixed pixels, reads between the two sides: the far side's depth is kept).
  std::vector<uint8_t>& edge = s.depth_edge;
  edge.assign(z.size(), 0);
  std::vector<double>& far = s.depth_far;
  far.assign(dev.mixed_pixel_fraction > 0 ? z.size() : 0, 0.0);
  for (int y = r.y0; y < r.y1; ++y) {
    for (int x = r.x0; x < r.x1; ++x) {
      const double zc = z[static_cast<size_t>(y) * w + x];
      if (zc <= 0) continue;
      const double gap = dev.edge_gap_m * zc * zc;
      for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
        const double zn = z[static_cast<size_t>(ny) * w + nx];
        if (zn <= 0 || std::abs(zn - zc) > gap) {
          const size_t i = static_cast<size_t>(y) * w + x;
          edge[i] = 1;
          if (!far.empty() && zn > zc && zn > far[i]) far[i] = zn;  // the far side of a jump, not a hole
        }
      }
    }
  }
}

namespace {

class SimSource final : public FrameSource {
 public:
  explicit SimSource(Simulator& sim) : sim_(sim) {}
  std::string Describe() const override { return "simulated rig (" + sim_.rig().source + ")"; }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return true; }
  std::optional<DepthFrame> NextDepth() override {
    const uint64_t i = depth_index_++;
    return sim_.RenderDepth(static_cast<double>(i) / sim_.rig().depth.fps, i);
  }
  std::optional<ColorFrame> NextColor() override {
    const uint64_t i = color_index_++;
    return sim_.RenderCamera({}, static_cast<double>(i) / sim_.rig().depth.fps, i).frame;
  }

 private:
  Simulator& sim_;
  uint64_t depth_index_ = 0, color_index_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> MakeSimSource(Simulator& sim) { return std::make_unique<SimSource>(sim); }

}  // namespace sar::sim
