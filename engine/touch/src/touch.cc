#include "sar/touch/touch.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "sar/core/error.h"
#include "sar/core/options.h"
#include "sar/core/yaml.h"

namespace sar::touch {

const OptionTable<TouchOptions>& TouchOptions::Table() {
  using O = TouchOptions;
  static const OptionTable<O> table =
      OptionTable<O>()
          .Add("min_points", &O::min_points, Range::AtLeast(1))
          .Add("release_points", &O::release_points, Range::AtLeast(0))
          .Add("dwell_s", &O::dwell_s, Range::AtLeast(0))
          .Add("dwell_play_pause_s", &O::dwell_play_pause_s, Range::AtLeast(0))
          .Add("release_s", &O::release_s, Range::AtLeast(0))
          .Add("min_height_m", &O::min_height_m, Range::AtLeast(0))
          .Add("max_height_m", &O::max_height_m, Range::Above(0))
          .Add("margin_m", &O::margin_m, Range{0, 0.05, false, true})
          .Add("max_speed_m_s", &O::max_speed_m_s, Range::Above(0))
          .Add("max_tip_outside_m", &O::max_tip_outside_m, Range::Above(0))
          .Add("pad_finger_radius_m", &O::pad_finger_radius_m, Range::Between(0.003, 0.02))
          .Add("background_frames", &O::background_frames, Range::AtLeast(0))
          .Add("background_sigmas", &O::background_sigmas, Range::AtLeast(0))
          .Add("background_min_m", &O::background_min_m, Range::AtLeast(0))
          .Add("seek_step", &O::seek_step, Range::Inside(0, 1))
          .Add("guard_m", &O::guard_m, Range{0, 0.2, false, true})
          .Add("max_cover_arc_deg", &O::max_cover_arc_deg, Range{0, 360, false, true})
          .Add("max_finger_width_m", &O::max_finger_width_m, Range::Above(0))
          .Add("min_finger_width_m", &O::min_finger_width_m, Range::AtLeast(0))
          .Add("max_contact_height_m", &O::max_contact_height_m, Range::Above(0))
          .Add("finger_girth_m", &O::finger_girth_m, Range::AtLeast(0))
          .Add("flying_pixel_neighbours", &O::flying_pixel_neighbours, Range::Between(0, 8))
          .Add("flying_pixel_m", &O::flying_pixel_m, Range::Above(0))
          // A file that lowers min_points below the default release_points lowers that too.
          .AfterLoad([](const YamlNode& n, O* o) {
            if (!n.Has("release_points")) o->release_points = std::min(o->release_points, o->min_points);
          })
          .Rule([](const O& o) {
            return o.release_points <= o.min_points ? "" : "release_points must be at most min_points";
          })
          .Rule([](const O& o) {
            return o.max_height_m > o.min_height_m ? "" : "max_height_m must be above min_height_m";
          });
  return table;
}

bool TouchOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void TouchOptions::Check() const { Table().Check(*this); }

TouchOptions LoadTouchOptions(const YamlNode& n) { return TouchOptions::Table().Load(n); }

const char* ToString(RegionState s) {
  switch (s) {
    case RegionState::kIdle:
      return "idle";
    case RegionState::kEntering:
      return "entering";
    case RegionState::kDwelling:
      return "dwelling";
    case RegionState::kFired:
      return "fired";
    case RegionState::kWaitingRelease:
      return "waiting_release";
  }
  return "?";
}

TouchDetector::TouchDetector(const PinholeCamera& k, const Pose& workbench_from_depth, TouchOptions options)
    : k_(k), workbench_from_depth_(workbench_from_depth), options_(options) {
  options_.Check();
  k_.Check();
  const size_t n = static_cast<size_t>(k_.width) * k_.height;
  rays_ = k_.PixelRays();
  bg_mean_.assign(n, 0.0);
  bg_m2_.assign(n, 0.0);
  bg_n_.assign(n, 0);
}

TouchDetector::Candidates TouchDetector::FindCandidates(const Region& r) const {
  // Project the box's corners; every pixel in their bounding rectangle may see into it.
  const Pose depth_from_region = workbench_from_depth_.Inverse() * r.workbench_from_region;
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (double sx : {-0.5, 0.5}) {
    for (double sy : {-0.5, 0.5}) {
      for (double z : {options_.min_height_m, options_.max_height_m}) {
        const double grow = 2 * (options_.margin_m + options_.guard_m);  // the guard ring too
        const Eigen::Vector3d p =
            depth_from_region * Eigen::Vector3d(sx * (r.size_m.x() + grow), sy * (r.size_m.y() + grow), z);
        if (p.z() <= 0.05) continue;
        const Eigen::Vector2d px = k_.Project(p);
        x0 = std::min(x0, px.x()), y0 = std::min(y0, px.y());
        x1 = std::max(x1, px.x()), y1 = std::max(y1, px.y());
      }
    }
  }
  Candidates c;
  c.bounds = {std::clamp(static_cast<int>(std::floor(x0)) - 2, 0, k_.width),
              std::clamp(static_cast<int>(std::floor(y0)) - 2, 0, k_.height),
              std::clamp(static_cast<int>(std::ceil(x1)) + 3, 0, k_.width),
              std::clamp(static_cast<int>(std::ceil(y1)) + 3, 0, k_.height)};
  for (int y = c.bounds.y0; y < c.bounds.y1; ++y) {
    for (int x = c.bounds.x0; x < c.bounds.x1; ++x) c.pixels.push_back(static_cast<uint32_t>(y * k_.width + x));
  }
  return c;
}

void TouchDetector::SetRegions(std::vector<Region> regions) {
  regions_ = std::move(regions);
  candidates_.clear();
  std::map<std::string, Machine> kept;
  std::map<std::string, RegionReport> reports;
  for (const Region& r : regions_) {
    SAR_CHECK_MSG(r.size_m.x() > 0 && r.size_m.y() > 0, "region " << r.name << " has no area");
    candidates_.push_back(FindCandidates(r));
    auto it = machines_.find(r.name);
    kept[r.name] = it != machines_.end() ? it->second : Machine{};
    reports[r.name] = reports_.count(r.name) ? reports_[r.name] : RegionReport{};
  }
  machines_ = std::move(kept);
  reports_ = std::move(reports);
}

TouchDetector::Bounds TouchDetector::CandidateBounds() const {
  Bounds b{k_.width, k_.height, 0, 0};
  for (const Candidates& c : candidates_) {
    b.x0 = std::min(b.x0, c.bounds.x0), b.y0 = std::min(b.y0, c.bounds.y0);
    b.x1 = std::max(b.x1, c.bounds.x1), b.y1 = std::max(b.y1, c.bounds.y1);
  }
  if (candidates_.empty()) b = {0, 0, 0, 0};
  return b;
}

bool TouchDetector::LearnBackground(const DepthFrame& f) {
  SAR_CHECK_MSG(f.width == k_.width && f.height == k_.height, "frame " << f.width << "x" << f.height);
  for (size_t i = 0; i < f.depth_mm.size(); ++i) {
    if (f.depth_mm[i] == 0) continue;
    const double z = f.depth_mm[i] / 1000.0;
    const double d = z - bg_mean_[i];
    bg_mean_[i] += d / ++bg_n_[i];
    bg_m2_[i] += d * (z - bg_mean_[i]);
  }
  ++background_count_;
  if (background_ready()) BuildNearestBackground();
  return background_ready();
}

void TouchDetector::BuildNearestBackground() {
  // A depth reading may come from a neighbouring pixel (lateral noise): at the edge of a part, a
  // bench pixel now and then reads the part's top. So a point must be nearer than every
  // background surface in a 5 x 5 neighbourhood, with the largest spread there.
  const int w = k_.width, h = k_.height, r = 2;
  near_.assign(bg_mean_.size(), 0.0f);
  near_sigma_.assign(bg_mean_.size(), 0.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double nearest = 1e9, spread = 0;
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
          const size_t j = static_cast<size_t>(ny) * w + nx;
          if (bg_n_[j] < 2) continue;
          nearest = std::min(nearest, bg_mean_[j]);
          spread = std::max(spread, std::sqrt(bg_m2_[j] / (bg_n_[j] - 1)));
        }
      }
      const size_t i = static_cast<size_t>(y) * w + x;
      near_[i] = nearest < 1e8 ? static_cast<float>(nearest) : 0.0f;  // 0: no background known
      near_sigma_[i] = static_cast<float>(spread);
    }
  }
}

void TouchDetector::Reset() {
  for (auto& [name, m] : machines_) {
    const bool touched = reports_[name].points >= options_.release_points && reports_[name].points > 0;
    m = Machine{};
    if (touched) {
      m.state = RegionState::kWaitingRelease;
      m.below = false;
    }
  }
}

namespace {

// The share of each frame's centroid in the smoothed one whose speed gates a dwell.
constexpr double kSpeedSmoothing = 0.3;

// Whether what lies in the guard ring `ring` (region frame, x y) around a touch at `c` with
// `count` points is something other than the finger making it (TouchOptions::guard_m).
bool CoveredByMoreThanAFinger(const std::vector<Eigen::Vector2d>& ring,
                              const Eigen::Vector2d& c,
                              int count,
                              const TouchOptions& o) {
  const int guard = static_cast<int>(ring.size());
  // Seen from the touch, in which directions does the ring hold points? Not counting those
  // within the finger's own girth of the touch: a finger wider than the button spills over its
  // edge on every side.
  constexpr int kSectors = 12;
  int in[kSectors] = {};
  int beyond = 0;
  for (const Eigen::Vector2d& q : ring) {
    if ((q - c).norm() < o.finger_girth_m) continue;
    ++beyond;
    const double a = std::atan2(q.y() - c.y(), q.x() - c.x()) + M_PI;  // 0 .. 2 pi
    ++in[std::min(kSectors - 1, static_cast<int>(a / (2 * M_PI) * kSectors))];
  }
  // A sector holds something when it has a good share of the ring's points (stray readings
  // at a finger's edge do not count).
  bool occupied[kSectors];
  for (int k = 0; k < kSectors; ++k) occupied[k] = in[k] >= std::max(3.0, 0.08 * static_cast<double>(beyond));
  // The occupied sectors in runs around the circle: two runs facing each other are two sides.
  int run_of[kSectors];
  int runs = 0, first_empty = -1;
  for (int k = 0; k < kSectors; ++k)
    if (!occupied[k]) first_empty = first_empty < 0 ? k : first_empty;
  for (int i = 1; i <= kSectors; ++i) {
    const int k = (first_empty + i) % kSectors;
    if (first_empty < 0) {
      run_of[k] = 0;  // all occupied: one run all around
      continue;
    }
    run_of[k] = occupied[k] ? (occupied[(k + kSectors - 1) % kSectors] ? runs : ++runs) : -1;
  }
  int longest_empty = 0;
  bool two_sided = false;
  for (int start = 0; start < kSectors; ++start) {
    int run = 0;
    while (run < kSectors && !occupied[(start + run) % kSectors]) ++run;
    longest_empty = std::max(longest_empty, run);
    for (int d = 5; d <= 7; ++d) {
      const int other = (start + d) % kSectors;
      two_sided |= occupied[start] && occupied[other] && run_of[start] != run_of[other];
    }
  }
  const double arc_deg = 360.0 * (kSectors - longest_empty) / kSectors;
  // How wide is what lies in the ring, across its direction from the touch? A finger's body is
  // at most its own width; a palm's edge is much wider.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& q : ring) mean += (q - c).normalized();
  const Eigen::Vector2d along = mean.norm() > 1e-9 ? mean.normalized() : Eigen::Vector2d::UnitX();
  std::vector<double> across;
  across.reserve(ring.size());
  for (const Eigen::Vector2d& q : ring) across.push_back((q - c).dot(Eigen::Vector2d(-along.y(), along.x())));
  std::sort(across.begin(), across.end());
  const double width = across[across.size() * 95 / 100] - across[across.size() * 5 / 100];
  // A finger comes from one side and is narrow; a forearm lies on two, a part all around, a palm
  // is wide, and the side of an arm lying past the region is a sliver much longer than what of
  // it falls into the region.
  const bool sliver = width < o.min_finger_width_m && guard > 3 * count;
  // (A fat finger's spill past a corner can face itself across it, but it is smaller than the
  // fingertip; an arm across the region is larger.)
  two_sided = two_sided && guard >= count;
  return two_sided || sliver || arc_deg > o.max_cover_arc_deg || width > o.max_finger_width_m;
}

// A first guess at where the fingertip's pad rests (region frame), and the direction its body
// goes (xy, unit): the blob of readings in the box and its guard ring is the finger, seen from
// above. Its long axis runs along the finger; the end where the readings are lower is the tip
// (the body rises towards the hand). The pad's centre is the finger's half width back from that
// end. A finger coming straight down is a disc, and then its centre.
Eigen::Vector2d RoughPad(const std::vector<Eigen::Vector3d>& blob, Eigen::Vector2d* body) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector3d& q : blob) mean += q.head<2>();
  mean /= static_cast<double>(blob.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector3d& q : blob) cov += (q.head<2>() - mean) * (q.head<2>() - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  Eigen::Vector2d along_axis = es.eigenvectors().col(1);
  const Eigen::Vector2d across_axis = es.eigenvectors().col(0);
  double height[2] = {0, 0};
  int count[2] = {0, 0};
  for (const Eigen::Vector3d& q : blob) {
    const int side = (q.head<2>() - mean).dot(along_axis) > 0 ? 1 : 0;
    height[side] += q.z();
    ++count[side];
  }
  if (count[0] > 0 && count[1] > 0 && height[1] / count[1] < height[0] / count[0])
    along_axis = -along_axis;  // + points to the body
  std::vector<double> along, across;
  along.reserve(blob.size());
  across.reserve(blob.size());
  for (const Eigen::Vector3d& q : blob) {
    along.push_back((q.head<2>() - mean).dot(along_axis));
    across.push_back((q.head<2>() - mean).dot(across_axis));
  }
  std::sort(along.begin(), along.end());
  std::sort(across.begin(), across.end());
  // Extremes by the third reading from each end: a stray reading or two does not move them.
  const size_t n = blob.size(), k = 2;
  const double end = along[k];
  const double half_width = std::min((across[n - 1 - k] - across[k]) / 2, (along[n - 1 - k] - end) / 2);
  *body = along_axis;
  return mean + (end + half_width) * along_axis;
}

// The closest distance between segments [p0, p1] and [q0, q1].
double SegmentDistance(const Eigen::Vector3d& p0,
                       const Eigen::Vector3d& p1,
                       const Eigen::Vector3d& q0,
                       const Eigen::Vector3d& q1) {
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0, t = 0;
  if (a < 1e-18 && e < 1e-18) return r.norm();
  if (a < 1e-18) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e < 1e-18) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), den = a * e - b * b;
      s = den > 1e-18 ? std::clamp((b * f - c * e) / den, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0, s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1, s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return (p0 + s * d1 - (q0 + t * d2)).norm();
}

// The closest distance from p to the segment [a, b].
double PointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-18), 0.0, 1.0);
  return (p - a - t * ab).norm();
}

// The finger as a capsule resting on the bench: the points within its radius r of its axis, a
// segment from the round tip's centre c (r above the bench) up along d as far as the box
// reaches. Parameters: c's x and y, and d as tilt from vertical and azimuth.
using CapsuleParams = Eigen::Vector4d;
constexpr double kCapsuleLengthM = 0.06;

// What the sensor tells about the finger (region frame): its readings lie on the capsule's
// surface, on whichever side of it the sensor sees; and the rays from the sensor that reach the
// bench near it (`clear`, each ray's end a little above the bench) do not pass through it.
struct FingerEvidence {
  std::vector<Eigen::Vector3d> readings;
  std::vector<Eigen::Vector3d> clear;
  Eigen::Vector3d sensor = Eigen::Vector3d::Zero();
};

// The capsule's axis: the tip's centre and the top, for a finger of radius r.
std::pair<Eigen::Vector3d, Eigen::Vector3d> CapsuleSegment(const CapsuleParams& q, double r) {
  const Eigen::Vector3d c(q[0], q[1], r);
  const Eigen::Vector3d d(std::sin(q[2]) * std::cos(q[3]), std::sin(q[2]) * std::sin(q[3]), std::cos(q[2]));
  return {c, c + kCapsuleLengthM * d};
}

// Levenberg-Marquardt on the capsule's parameters from `q` (numeric derivatives): a reading's
// residual is its distance from the surface (Huber beyond 1.5 mm: the sensor's noise), a clear
// ray's how deep the capsule reaches into it. The tilt stays within 0-80 degrees. The cost of
// the fit in *cost.
CapsuleParams FitCapsule(const FingerEvidence& ev, double r, CapsuleParams q, double* cost) {
  constexpr double kDelta = 0.0015;
  const size_t n = ev.readings.size(), m = ev.clear.size();
  auto residuals = [&](const CapsuleParams& x, Eigen::VectorXd* res) {
    const auto [c, top] = CapsuleSegment(x, r);
    res->resize(static_cast<Eigen::Index>(n + m));
    for (size_t i = 0; i < n; ++i) {
      const double e = PointSegmentDistance(ev.readings[i], c, top) - r;
      const double a = std::abs(e);  // Huber as a residual: beyond delta it grows as a square root
      (*res)[static_cast<Eigen::Index>(i)] =
          a < kDelta ? e : std::copysign(std::sqrt(2 * kDelta * a - kDelta * kDelta), e);
    }
    for (size_t i = 0; i < m; ++i)
      (*res)[static_cast<Eigen::Index>(n + i)] = std::max(0.0, r - SegmentDistance(ev.sensor, ev.clear[i], c, top));
  };
  auto clamp = [](CapsuleParams* x) { (*x)[2] = std::clamp((*x)[2], 0.0, 80.0 * M_PI / 180); };
  clamp(&q);
  Eigen::VectorXd res, trial;
  residuals(q, &res);
  *cost = res.squaredNorm();
  double lambda = 1e-3;
  const CapsuleParams steps(1e-4, 1e-4, 1e-3, 1e-3);
  Eigen::MatrixXd jac(static_cast<Eigen::Index>(n + m), 4);
  for (int it = 0; it < 30; ++it) {
    for (int k = 0; k < 4; ++k) {
      CapsuleParams x = q;
      x[k] += steps[k];
      residuals(x, &trial);
      jac.col(k) = (trial - res) / steps[k];
    }
    const Eigen::Matrix4d jtj = jac.transpose() * jac;
    const CapsuleParams jtr = jac.transpose() * res;
    bool improved = false;
    for (int tries = 0; tries < 8; ++tries) {
      Eigen::Matrix4d a = jtj;
      a.diagonal() = a.diagonal() * (1 + lambda) + CapsuleParams::Constant(1e-12);
      CapsuleParams x = q - a.ldlt().solve(jtr);
      clamp(&x);
      residuals(x, &trial);
      const double c2 = trial.squaredNorm();
      if (c2 < *cost) {
        improved = *cost - c2 > 1e-12;
        q = x, res = trial, *cost = c2;
        lambda = std::max(lambda / 4, 1e-7);
        break;
      }
      lambda *= 8;
    }
    if (!improved) break;
  }
  return q;
}

// Where the fingertip's pad rests (region frame): under the centre of the round tip of the
// capsule of radius `radius_m`, resting on the bench, that fits what the sensor tells about the
// finger, started from the rough guess near vertical and tilted 40 degrees towards its body; the
// better fit. The readings are the finger's surface on the side the sensor sees, so the tip's
// centre lies a radius behind them, and the rays past the tip that reach the bench bound where
// it ends. (The rough guess takes the readings' outline for the finger's: off by 4.0 mm median,
// 10.1 mm p95, on pads beside a button on the structured-light twin, against 2.9 and 7.2 mm:
// docs/teaching.md.) None from too few readings. (TouchOptions::max_tip_outside_m.)
std::optional<Eigen::Vector2d> EstimatePad(FingerEvidence ev, double radius_m) {
  if (ev.readings.size() < 10) return std::nullopt;
  Eigen::Vector2d body;
  const Eigen::Vector2d rough = RoughPad(ev.readings, &body);
  // The clear rays that matter end near the finger.
  Eigen::Vector2d lo = ev.readings[0].head<2>(), hi = lo;
  for (const Eigen::Vector3d& p : ev.readings) lo = lo.cwiseMin(p.head<2>()), hi = hi.cwiseMax(p.head<2>());
  const double grow = 1.5 * radius_m;
  ev.clear.erase(std::remove_if(ev.clear.begin(),
                                ev.clear.end(),
                                [&](const Eigen::Vector3d& p) {
                                  return (p.head<2>().array() < lo.array() - grow).any() ||
                                         (p.head<2>().array() > hi.array() + grow).any();
                                }),
                 ev.clear.end());
  CapsuleParams best = CapsuleParams::Zero();
  double best_cost = std::numeric_limits<double>::infinity();
  for (double tilt_deg : {5.0, 40.0}) {
    double cost = 0;
    const CapsuleParams fit =
        FitCapsule(ev, radius_m, {rough.x(), rough.y(), tilt_deg * M_PI / 180, std::atan2(body.y(), body.x())}, &cost);
    if (cost < best_cost) best = fit, best_cost = cost;
  }
  return Eigen::Vector2d(best[0], best[1]);
}

}  // namespace

TouchDetector::Reading TouchDetector::Measure(size_t ri, const DepthFrame& f) const {
  const bool bg = background_ready();
  const Region& region = regions_[ri];
  const Pose region_from_workbench = region.workbench_from_region.Inverse();
  const Eigen::Matrix3d rr = region_from_workbench.RotationMatrix() * workbench_from_depth_.RotationMatrix();
  const Eigen::Vector3d rt = region_from_workbench * workbench_from_depth_.translation();
  const double hx = region.size_m.x() / 2 + options_.margin_m, hy = region.size_m.y() / 2 + options_.margin_m;
  const double gx = hx + options_.guard_m, gy = hy + options_.guard_m;
  Reading reading;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector2d> ring;
  FingerEvidence finger;  // box and ring: the finger's readings, region frame; and clear rays
  finger.sensor = rt;
  std::vector<uint32_t> background;  // pixels whose rays reach the bench (buttons only)
  const bool button = region.kind == Region::Kind::kButton;
  double lowest[3] = {1e9, 1e9, 1e9};
  for (uint32_t i : candidates_[ri].pixels) {
    const uint16_t mm = f.depth_mm[i];
    if (mm == 0) continue;
    const double z = mm / 1000.0;
    if (bg && near_[i] > 0 &&
        z > near_[i] - std::max(options_.background_sigmas * near_sigma_[i], options_.background_min_m)) {
      if (button) background.push_back(i);  // a clear ray, back-projected only if the pad is fitted
      continue;
    }
    const Eigen::Vector3d p = rr * (rays_[i].cast<double>() * z) + rt;  // in the region's frame
    if (p.z() < options_.min_height_m || p.z() > options_.max_height_m || std::abs(p.x()) > gx || std::abs(p.y()) > gy)
      continue;
    if (IsFlyingPixel(f,
                      static_cast<int>(i % f.width),
                      static_cast<int>(i / f.width),
                      options_.flying_pixel_neighbours,
                      options_.flying_pixel_m))
      continue;
    finger.readings.push_back(p);
    if (std::abs(p.x()) > hx || std::abs(p.y()) > hy) {
      ring.emplace_back(p.x(), p.y());
      continue;
    }
    ++reading.count;
    sum += p;
    // The three lowest readings, lowest first.
    for (int k = 0; k < 3; ++k) {
      if (p.z() < lowest[k]) {
        for (int j = 2; j > k; --j) lowest[j] = lowest[j - 1];
        lowest[k] = p.z();
        break;
      }
    }
  }
  // Strips only: a button's guard ring already tells an arm from a finger, and on the
  // structured-light twin the rule cost buttons 7 of 200 realistic presses (near-vertical
  // fingers whose lowest readings are lost to the background's band).
  reading.reaches_down = region.kind != Region::Kind::kStrip || lowest[2] < options_.max_contact_height_m;
  reading.guard_count = static_cast<int>(ring.size());
  // Only buttons: a strip's box is long, and its touch must reach down instead.
  if (button && finger.readings.size() >= 10) {
    // The background: these rays reach the bench past whatever stands near the button. Each
    // ends a little above the bench, where a finger pressing on it would already be in the way.
    const double up = options_.min_height_m;
    for (uint32_t i : background) {
      const Eigen::Vector3d p = rr * (rays_[i].cast<double>() * (f.depth_mm[i] / 1000.0)) + rt;
      if (p.z() < up && rt.z() > up) finger.clear.push_back(p + (rt - p) * (up - p.z()) / (rt.z() - p.z()));
    }
    reading.pad =
        EstimatePad(std::move(finger), options_.pad_finger_radius_m);  // too few readings to tell: no objection
    if (reading.pad)
      reading.tip_outside_m = std::max({std::abs(reading.pad->x()) - hx, std::abs(reading.pad->y()) - hy, 0.0});
  }
  if (reading.count > 0 && reading.guard_count >= options_.min_points)
    reading.covered = CoveredByMoreThanAFinger(ring, (sum / reading.count).head<2>(), reading.count, options_);
  if (reading.count > 0) {
    const Eigen::Vector3d c = sum / reading.count;
    reading.centroid_wb = region.workbench_from_region * c;
    if (region.kind == Region::Kind::kStrip) {
      const bool along_x = region.size_m.x() >= region.size_m.y();
      reading.fraction =
          std::clamp(along_x ? c.x() / region.size_m.x() + 0.5 : c.y() / region.size_m.y() + 0.5, 0.0, 1.0);
    }
  }
  return reading;
}

void TouchDetector::Advance(
    const Region& region, const Reading& reading, double t, Machine* machine, std::vector<TouchEvent>* events) const {
  Machine& m = *machine;
  const double fraction = reading.fraction;
  const Eigen::Vector3d& centroid_wb = reading.centroid_wb;
  const bool present = reading.count >= options_.min_points && !reading.covered && reading.reaches_down;
  const bool absent = reading.count < options_.release_points || reading.count == 0 || reading.covered;
  const double dwell = region.dwell_s >= 0 ? region.dwell_s : options_.dwell_s;
  auto fire = [&](TouchEvent::Kind kind) {
    TouchEvent e;
    e.kind = kind;
    e.region = region.name;
    e.time_s = t;
    e.fraction = fraction < 0 ? 0 : fraction;
    e.centroid = centroid_wb;
    events->push_back(e);
  };
  switch (m.state) {
    case RegionState::kIdle:
      if (present) {
        m.state = RegionState::kEntering;
        m.since_s = t;
        m.smooth_xy = centroid_wb.head<2>();
      }
      break;
    case RegionState::kEntering:
    case RegionState::kDwelling: {
      // A frame or two without the finger (a noisy reading, a flicker of the guard ring) does not
      // end the dwell; absent for release_s, it does. Nothing fires while it is absent.
      if (absent) {
        if (m.absent_since_s < 0) m.absent_since_s = t;
        if (t - m.absent_since_s >= options_.release_s || m.state == RegionState::kEntering) {
          m.state = RegionState::kIdle;
          m.absent_since_s = -1;
        }
        break;
      }
      m.absent_since_s = -1;
      const double dt = t - m.last_time_s;
      // Moving: the speed of the centroid across the bench, smoothed (its height, and its place
      // from a few points, jump with the sensor's noise; a finger crossing a box moves it steadily).
      const Eigen::Vector2d before = m.smooth_xy;
      m.smooth_xy += kSpeedSmoothing * (centroid_wb.head<2>() - m.smooth_xy);
      if (dt > 0 && (m.smooth_xy - before).norm() / dt > options_.max_speed_m_s) m.since_s = t;
      // A fingertip beside the button (its body or side leaning in) holds the dwell back.
      if (region.kind == Region::Kind::kButton && reading.tip_outside_m > options_.max_tip_outside_m) m.since_s = t;
      m.state = RegionState::kDwelling;
      if (t - m.since_s >= dwell) {
        m.state = region.kind == Region::Kind::kStrip ? RegionState::kFired : RegionState::kWaitingRelease;
        fire(region.kind == Region::Kind::kStrip ? TouchEvent::Kind::kSeek : TouchEvent::Kind::kPress);
        m.last_fraction = fraction;
        m.below = false;
      }
      break;
    }
    case RegionState::kFired:  // strips: dragging
      if (absent) {
        m.state = RegionState::kWaitingRelease;
        m.below = true;
        m.since_s = t;
      } else if (present && fraction >= 0 && std::abs(fraction - m.last_fraction) >= options_.seek_step) {
        fire(TouchEvent::Kind::kSeek);
        m.last_fraction = fraction;
      }
      break;
    case RegionState::kWaitingRelease:
      if (!absent) {
        m.below = false;
      } else if (!m.below) {
        m.below = true;
        m.since_s = t;
      }
      if (m.below && t - m.since_s >= options_.release_s) m.state = RegionState::kIdle;
      break;
  }
  m.last_time_s = t;
}

std::vector<TouchEvent> TouchDetector::Process(const DepthFrame& f) {
  SAR_CHECK_MSG(f.width == k_.width && f.height == k_.height, "frame " << f.width << "x" << f.height);
  const double t = f.timestamp_s;
  std::vector<TouchEvent> events;
  for (size_t ri = 0; ri < regions_.size(); ++ri) {
    const Region& region = regions_[ri];
    const Reading reading = Measure(ri, f);
    Machine& m = machines_[region.name];
    Advance(region, reading, t, &m, &events);
    RegionReport& rep = reports_[region.name];
    rep.points = reading.count;
    rep.covered = reading.covered;
    rep.guard_points = reading.guard_count;
    rep.tip_outside_m = reading.tip_outside_m;
    rep.pad.reset();
    if (reading.pad) rep.pad = region.workbench_from_region * Eigen::Vector3d(reading.pad->x(), reading.pad->y(), 0);
    rep.centroid.reset();
    rep.fraction.reset();
    if (reading.count > 0) rep.centroid = reading.centroid_wb;
    if (reading.fraction >= 0) rep.fraction = reading.fraction;
    const double dwell = region.dwell_s >= 0 ? region.dwell_s : options_.dwell_s;
    rep.state = m.state;
    rep.progress = (m.state == RegionState::kEntering || m.state == RegionState::kDwelling) && dwell > 0
                       ? std::clamp((t - m.since_s) / dwell, 0.0, 1.0)
                       : (m.state == RegionState::kFired || m.state == RegionState::kWaitingRelease ? 1.0 : 0.0);
  }
  return events;
}

}  // namespace sar::touch
