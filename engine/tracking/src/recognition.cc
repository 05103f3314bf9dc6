#include "sar/tracking/recognition.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <functional>
#include <future>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "geometry.h"
#include "sar/assets/rests.h"
#include "sar/core/error.h"
#include "sar/registration/cloud.h"

namespace sar::tracking {

using registration::AlignReport;
using registration::Cloud;

RecognitionOptions::RecognitionOptions() {
  // Scored on the readings near the part only (the object may hold others), a hand in front of
  // it left out, and the same acceptance as the placement check's search.
  search.inlier_distance_m = 0.004;
  search.min_inlier_fraction = 0.5;
  search.max_rmse_m = 0.003;
  search.max_iterations = 5000;
  search.occluder_gap_m = 0.01;
  search.score_margin_m = 0.004;
  refine.max_distance_m = 0.01;
  refine.max_iterations = 30;
}

const char* ToString(RecognizedObject::Kind kind) {
  switch (kind) {
    case RecognizedObject::Kind::kPart:
      return "part";
    case RecognizedObject::Kind::kAmbiguous:
      return "ambiguous";
    case RecognizedObject::Kind::kUnknown:
      return "unknown";
  }
  return "?";
}

KnownPart PrepareKnownPart(const std::string& name, const Mesh& mesh, const std::string& cache_dir) {
  registration::ModelOptions mo;
  mo.visible_only = false;
  mo.iss_keypoints = true;
  KnownPart p;
  p.name = name;
  p.model = registration::Model::Prepare(mesh, 1.0, mo, cache_dir);
  mo.iss_keypoints = false;
  p.dense = registration::Model::Prepare(mesh, 1.0, mo, cache_dir);
  p.symmetry = FindTurnSymmetry(*p.model);
  p.rests = FindRests(*p.model);
  return p;
}

std::vector<Eigen::Vector3d> FindRests(const registration::Model& model, double min_share) {
  const std::vector<Eigen::Vector3f>& pts = model.points();
  if (pts.empty()) return {};
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : pts) centre += p.cast<double>();
  centre /= static_cast<double>(pts.size());
  std::vector<Eigen::Vector3d> out;
  for (const BenchRest& r : BenchRests(pts, centre, min_share)) out.push_back(r.down);
  return out;
}

BenchRecognizer::BenchRecognizer(const PinholeCamera& k,
                                 const Pose& workbench_from_depth,
                                 std::vector<KnownPart> parts,
                                 RecognitionOptions options)
    : k_(k), workbench_from_depth_(workbench_from_depth), parts_(std::move(parts)), o_(options) {
  for (const KnownPart& p : parts_) {
    if (!p.model) throw InputError({"", 0, 0, "parts." + p.name}, "the part has no model to recognise it by");
  }
  rays_ = DepthRays(k);
}

void BenchRecognizer::SetBackground(const std::vector<const DepthFrame*>& frames) {
  background_mm_.assign(rays_.size(), 0);
  sigma_mm_.assign(rays_.size(), 0);
  background_frames_ = static_cast<int>(frames.size());
  if (frames.empty()) return;
  std::vector<uint16_t> v;
  std::vector<int> dev;
  for (size_t i = 0; i < rays_.size(); ++i) {
    v.clear();
    for (const DepthFrame* f : frames) {
      SAR_CHECK_MSG(f->width == k_.width && f->height == k_.height, "a background frame of another size");
      if (f->depth_mm[i]) v.push_back(f->depth_mm[i]);
    }
    // A pixel that reads in fewer than half the frames has no background: anything there is new.
    if (2 * v.size() < frames.size()) continue;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    const uint16_t m = v[v.size() / 2];
    background_mm_[i] = m;
    // Its noise: the median absolute deviation, as a standard deviation.
    dev.clear();
    for (uint16_t d : v) dev.push_back(std::abs(static_cast<int>(d) - m));
    std::nth_element(dev.begin(), dev.begin() + static_cast<long>(dev.size() / 2), dev.end());
    sigma_mm_[i] = 1.4826f * static_cast<float>(dev[dev.size() / 2]);
  }
  // At a depth edge, the nearest of it round each pixel: a reading at the edge of a bin's wall
  // flickers between the wall and the floor behind it, and is the wall's. Elsewhere the pixel's
  // own (the nearest of its neighbours' medians would lie a noise's width in front of the bench,
  // and a plate lying flat on it would read as bench).
  const std::vector<uint16_t> median = background_mm_;
  const int edge_mm = static_cast<int>(std::lround(o_.background_edge_m * 1000));
  for (int y = 0; y < k_.height; ++y) {
    for (int x = 0; x < k_.width; ++x) {
      uint16_t nearest = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= k_.width || yy >= k_.height) continue;
          const uint16_t b = median[static_cast<size_t>(yy) * k_.width + xx];
          if (b && (!nearest || b < nearest)) nearest = b;
        }
      }
      uint16_t& b = background_mm_[static_cast<size_t>(y) * k_.width + x];
      if (!b || b - nearest > edge_mm) b = nearest;
    }
  }
  // What a part can stand on: the background's heights per cell of the bench.
  const Eigen::Matrix3f rot = workbench_from_depth_.RotationMatrix().cast<float>();
  const Eigen::Vector3f trans = workbench_from_depth_.translation().cast<float>();
  std::vector<Eigen::Vector3f> points;
  Eigen::AlignedBox2d area;
  for (size_t i = 0; i < rays_.size(); ++i) {
    if (!background_mm_[i] || std::isnan(rays_[i].x())) continue;
    points.push_back(rot * (rays_[i] * (background_mm_[i] * 0.001f)) + trans);
    area.extend(points.back().head<2>().cast<double>());
  }
  support_lo_.clear(), support_hi_.clear(), support_w_ = support_h_ = 0;
  if (points.empty()) return;
  const double cell = o_.support_cell_m;
  support_origin_ = area.min();
  support_w_ = static_cast<int>(std::ceil(area.sizes().x() / cell)) + 1;
  support_h_ = static_cast<int>(std::ceil(area.sizes().y() / cell)) + 1;
  support_lo_.assign(static_cast<size_t>(support_w_) * support_h_, std::numeric_limits<float>::infinity());
  support_hi_.assign(support_lo_.size(), -std::numeric_limits<float>::infinity());
  for (const Eigen::Vector3f& p : points) {
    const int cx = static_cast<int>((p.x() - support_origin_.x()) / cell);
    const int cy = static_cast<int>((p.y() - support_origin_.y()) / cell);
    const size_t c = static_cast<size_t>(cy) * support_w_ + cx;
    support_lo_[c] = std::min(support_lo_[c], p.z());
    support_hi_[c] = std::max(support_hi_[c], p.z());
  }
}

namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

Eigen::AlignedBox3d BoxOf(const std::vector<Eigen::Vector3f>& points) {
  Eigen::AlignedBox3d b;
  for (const Eigen::Vector3f& p : points) b.extend(p.cast<double>());
  return b;
}

// One part's fit to an object's readings, and which of them it explains.
struct Fit {
  int part = -1;
  AlignReport report;
  double confidence = 0;
  std::vector<char> explained;
  int count = 0;
  int searched = -1;  ///< the part searched for (`part` is -1 when it was not found)
  /// Readings it does not explain beside it, as high as it (not what it stands on, nor a hand
  /// over it): the rest of a bigger thing it was fitted into.
  int beside = 0;
  double through = 0;  ///< of its points facing the sensor, the share the sensor reads past
};

Fit Explain(const KnownPart& part, const Cloud& cloud, const AlignReport& a, double explained_m, double beside_m) {
  Fit f;
  f.report = a;
  f.confidence = a.inlier_fraction * std::max(0.0, a.coverage);
  f.explained.assign(cloud.points.size(), 0);
  const Pose model_from_workbench = a.target_from_model.Inverse();
  const float d2 = static_cast<float>(explained_m * explained_m);
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const Eigen::Vector3f q = (model_from_workbench * cloud.points[i].cast<double>()).cast<float>();
    const int n = part.model->Nearest(q);
    if (n >= 0 && (part.model->points()[static_cast<size_t>(n)] - q).squaredNorm() < d2) {
      f.explained[i] = 1;
      ++f.count;
    }
  }
  const Eigen::AlignedBox3d box = PosedBounds(*part.model, a.target_from_model);
  const Eigen::Vector3d grow(beside_m, beside_m, 0);
  const Eigen::AlignedBox3d zone(box.min() - grow + Eigen::Vector3d(0, 0, 0.003), box.max() + grow);
  for (size_t i = 0; i < cloud.points.size(); ++i)
    f.beside += !f.explained[i] && zone.contains(cloud.points[i].cast<double>());
  return f;
}

// Sets what a fit at a pose says of free space (Fit::through).
using Judge = std::function<void(const Pose& target_from_model, Fit* f)>;

// Whether a fit explains all of its object (but a twentieth), with nothing beside it and nothing
// seen through.
bool Whole(const Fit& f) {
  return !f.explained.empty() && f.count >= 0.95 * static_cast<double>(f.explained.size()) && f.beside == 0 &&
         f.through <= 0.01;
}

// Whether a fit could be the part: sure enough, few readings beside it that it does not explain,
// not seen through, and its readings close to it. (Whether it stands on something is the recognizer's to say.)
bool Takeable(const Fit& f, const RecognitionOptions& o) {
  // A whole fit may be less sure: a thin part (a bracket on its side) gives few readings of its
  // plates' edges.
  return f.part >= 0 && f.confidence >= (Whole(f) ? o.min_whole_confidence : o.min_confidence) &&
         f.beside <= std::max(o.min_object_points / 2.0, o.max_beside * f.count) && f.through <= o.max_seen_through &&
         f.report.rmse_m <= o.max_rmse_m;
}

// How good a fit is for the choice between a part's fits: one that could be taken before one that
// could not, then the most readings explained, weighted by how sure.
double Score(const Fit& f, const RecognitionOptions& o) {
  if (f.part < 0) return -1;
  return (Takeable(f, o) ? 1e6 : 0) + f.count * f.confidence;
}

// The part fitted from `from` (ICP out to 3 cm, then the recognizer's), kept in `best` when it
// scores higher.
void FitFrom(const KnownPart& part,
             const Cloud& cloud,
             const Pose& from,
             const RecognitionOptions& o,
             const Judge& judge,
             Fit* best) {
  registration::IcpOptions coarse = o.refine;
  coarse.max_distance_m = 0.03;
  const AlignReport c = registration::RefineIcp(*part.model, cloud, from, coarse, o.search);
  if (c.coverage < 0) return;
  const AlignReport a = registration::RefineIcp(*part.model, cloud, c.target_from_model, o.refine, o.search);
  if (!a.success || a.coverage < 0) return;
  Fit f = Explain(part, cloud, a, o.explained_m, o.beside_m);
  f.part = 0;
  judge(a.target_from_model, &f);
  if (Score(f, o) > Score(*best, o)) *best = std::move(f);
}

// A part the same at every turn about its axis (a bolt, a shaft, a bearing) fitted with its axis
// along each of the object's principal directions, either way, from the readings' middle: its
// turn about the axis is no unknown, and a bolt standing on its end, seen from the side, gives
// a few dozen readings along a line in which the feature search finds no consistent triple.
// The best of the six fits (coarse ICP, then the recognizer's).
// How points spread: their mean, and the eigen-decomposition of their scatter about it (the
// principal directions, the longest last).
Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> Spread(const std::vector<Eigen::Vector3f>& points,
                                                      Eigen::Vector3d* mean) {
  *mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : points) *mean += p.cast<double>();
  *mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - *mean;
    cov += d * d.transpose();
  }
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov);
}

Fit AxisFit(const KnownPart& part,
            const Cloud& cloud,
            const RecognitionOptions& o,
            const Judge& judge,
            const std::vector<Eigen::Vector3d>& hints) {
  Fit best;
  if (cloud.points.size() < 10) return best;
  Eigen::Vector3d mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig = Spread(cloud.points, &mean);
  const Eigen::Vector3d middle = part.model->bounds().center().cast<double>();
  std::vector<Eigen::Vector3d> axes = {eig.eigenvectors().col(0), eig.eigenvectors().col(1), eig.eigenvectors().col(2)};
  for (const Eigen::Vector3d& h : hints)
    if (std::all_of(axes.begin(), axes.end(), [&](const Eigen::Vector3d& a) { return std::abs(a.dot(h)) < 0.97; }))
      axes.push_back(h);
  // Part of it hidden (by a bin's wall, another part): along a principal direction of the
  // readings they are shorter than the part, and its middle is not theirs. Its ends at their
  // ends instead, tried when no fit from the middle could be taken.
  std::vector<Pose> shifted;
  const Eigen::Vector3f size = part.model->bounds().sizes();
  const double across = std::max(size.x(), size.y()), length = size.z();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;  // the readings along each direction
  for (const Eigen::Vector3f& p : cloud.points) {
    const Eigen::Vector3d c = eig.eigenvectors().transpose() * (p.cast<double>() - mean);
    lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
  }
  for (const Eigen::Vector3d& axis : axes) {
    for (double sign : {1.0, -1.0}) {
      const Eigen::Vector3d e = sign * axis;
      const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), e);
      const Pose from(q, mean - q * middle);
      FitFrom(part, cloud, from, o, judge, &best);
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d d = eig.eigenvectors().col(k);
        const double extent = std::abs(d.dot(e)) > 0.9 ? length : across;  // the part's along d
        if (extent - (hi(k) - lo(k)) <= o.rest_shift_m) continue;
        for (const double c : {lo(k) + extent / 2, hi(k) - extent / 2})
          shifted.emplace_back(q, mean + c * d - q * middle);
      }
    }
  }
  if (!Takeable(best, o))
    for (const Pose& from : shifted) FitFrom(part, cloud, from, o, judge, &best);
  return best;
}

// A part lying on the bench or a bin's floor as it can rest (KnownPart::rests): for each rest,
// its long side along the object's readings' long side seen from above (at each of four
// quarter turns), its top at their top, its middle over theirs; then coarse ICP and the
// recognizer's. The best of these fits. A flat bracket gives the feature search a few dozen
// readings with no salient point; how it lies leaves only its turn about the vertical unknown.
Fit RestFit(const KnownPart& part, const Cloud& cloud, const RecognitionOptions& o, const Judge& judge) {
  Fit best;
  if (cloud.points.size() < 10 || part.rests.empty()) return best;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double top = -1e9;
  for (const Eigen::Vector3f& p : cloud.points) mean += p.head<2>().cast<double>(), top = std::max(top, 1.0 * p.z());
  mean /= static_cast<double>(cloud.points.size());
  auto long_side = [](const std::vector<Eigen::Vector2d>& xy, const Eigen::Vector2d& m) {
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const Eigen::Vector2d& q : xy) cov += (q - m) * (q - m).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    const Eigen::Vector2d e = eig.eigenvectors().col(1);
    return std::atan2(e.y(), e.x());
  };
  std::vector<Eigen::Vector2d> seen;
  for (const Eigen::Vector3f& p : cloud.points) seen.push_back(p.head<2>().cast<double>());
  const double seen_angle = long_side(seen, mean);
  // The readings' extent along their long side.
  const Eigen::Vector2d along(std::cos(seen_angle), std::sin(seen_angle));
  double seen_lo = 1e9, seen_hi = -1e9;
  for (const Eigen::Vector2d& p : seen)
    seen_lo = std::min(seen_lo, p.dot(along)), seen_hi = std::max(seen_hi, p.dot(along));
  std::vector<Pose> shifted;  // starts with its ends at the readings' ends, tried after the others
  for (const Eigen::Vector3d& down : part.rests) {
    const Eigen::Quaterniond lay = Eigen::Quaterniond::FromTwoVectors(down, -Eigen::Vector3d::UnitZ());
    // The model's points the sensor could see from above when it lies so: per 5 mm cell of its
    // footprint, the highest.
    std::map<std::pair<int, int>, Eigen::Vector3d> upper;
    for (const Eigen::Vector3f& p : part.model->points()) {
      const Eigen::Vector3d q = lay * p.cast<double>();
      const std::pair<int, int> c{static_cast<int>(std::floor(q.x() / 0.005)),
                                  static_cast<int>(std::floor(q.y() / 0.005))};
      auto it = upper.find(c);
      if (it == upper.end() || it->second.z() < q.z()) upper[c] = q;
    }
    std::vector<Eigen::Vector2d> xy;
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    double model_top = -1e9;
    for (const auto& [c, q] : upper)
      xy.push_back(q.head<2>()), m += q.head<2>(), model_top = std::max(model_top, q.z());
    m /= static_cast<double>(xy.size());
    const double model_angle = long_side(xy, m);
    for (int quarter = 0; quarter < 4; ++quarter) {
      const double yaw = seen_angle - model_angle + quarter * M_PI / 2;
      const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())) * lay;
      const Eigen::Rotation2Dd turn(yaw);
      const Eigen::Vector2d mid = turn * m;
      const Eigen::Vector2d at = mean - mid;
      FitFrom(part, cloud, Pose(q, Eigen::Vector3d(at.x(), at.y(), top - model_top)), o, judge, &best);
      // Part of it hidden (by a bin's wall, another part): the readings are shorter than the
      // part along their long side, and its middle is not over theirs. Its ends at their ends
      // instead, tried when no fit from the middle could be taken.
      double lo = 1e9, hi = -1e9;
      for (const Eigen::Vector2d& p : xy) {
        const double c = (turn * p + at).dot(along);
        lo = std::min(lo, c), hi = std::max(hi, c);
      }
      if ((hi - lo) - (seen_hi - seen_lo) > o.rest_shift_m) {
        for (const double a : {seen_lo - lo, seen_hi - hi}) {
          const Eigen::Vector2d t = at + a * along;
          shifted.emplace_back(q, Eigen::Vector3d(t.x(), t.y(), top - model_top));
        }
      }
    }
  }
  if (!Takeable(best, o))
    for (const Pose& from : shifted) FitFrom(part, cloud, from, o, judge, &best);
  return best;
}

std::string Describe(const Eigen::AlignedBox3d& box, int points) {
  std::ostringstream os;
  const Eigen::Vector3d s = box.sizes() * 1000;
  os << points << " readings, " << std::lround(s.x()) << " x " << std::lround(s.y()) << " x " << std::lround(s.z())
     << " mm";
  return os.str();
}

}  // namespace

bool BenchRecognizer::OnGround(const Eigen::Vector3f& p) const {
  if (support_w_ == 0) return false;
  const int cx = static_cast<int>(std::floor((p.x() - support_origin_.x()) / o_.support_cell_m));
  const int cy = static_cast<int>(std::floor((p.y() - support_origin_.y()) / o_.support_cell_m));
  if (cx < 0 || cy < 0 || cx >= support_w_ || cy >= support_h_) return false;
  const size_t c = static_cast<size_t>(cy) * support_w_ + cx;
  const float g = static_cast<float>(o_.ground_m);
  if (support_lo_[c] > support_hi_[c]) return false;  // the background read nothing there
  // On the bench itself `bench_above_m` says what is the bench's: a bracket's leg lying flat is
  // a 4 mm plate.
  const float bench = static_cast<float>(o_.bench_above_m);
  return (support_lo_[c] > bench && p.z() <= support_lo_[c] + g) ||
         (support_hi_[c] > bench && std::abs(p.z() - support_hi_[c]) <= g);
}

std::vector<Eigen::Vector3f> BenchRecognizer::Foreground(const DepthFrame& frame, int pooled) const {
  SAR_CHECK_MSG(pooled >= 1, "a frame pooled from " << pooled << " frames");
  SAR_CHECK_MSG(frame.width == k_.width && frame.height == k_.height, "a depth frame of another size");
  std::vector<Eigen::Vector3f> fg;
  const Eigen::Matrix3f rot = workbench_from_depth_.RotationMatrix().cast<float>();
  const Eigen::Vector3f trans = workbench_from_depth_.translation().cast<float>();
  // A reading is in front of the background when it is nearer by more than background_m and by
  // more than background_sigmas of the difference's noise: a pixel's own noise (deeper in a bin,
  // at a wall's edge, it is more) in the mean of `pooled` frames and in the median of the
  // background's (whose variance is pi / 2 times the mean's).
  const float bg_mm = static_cast<float>(o_.background_m * 1000);
  const float noise = static_cast<float>(
      o_.background_sigmas * std::sqrt(1.0 / pooled + (background_frames_ ? M_PI / 2 / background_frames_ : 0.0)));
  for (size_t i = 0; i < rays_.size(); ++i) {
    const uint16_t mm = frame.depth_mm[i];
    if (mm == 0 || std::isnan(rays_[i].x())) continue;
    if (!background_mm_.empty() && background_mm_[i] &&
        static_cast<float>(mm) > background_mm_[i] - std::max(bg_mm, noise * sigma_mm_[i]))
      continue;
    const Eigen::Vector3f p = rot * (rays_[i] * (mm * 0.001f)) + trans;
    if (p.z() < o_.bench_above_m || OnGround(p)) continue;
    fg.push_back(p);
  }
  std::vector<Eigen::Vector3f> thin;
  for (int i : registration::VoxelSubsampleIndices(fg, o_.voxel_m)) thin.push_back(fg[static_cast<size_t>(i)]);
  return thin;
}

BenchRecognition BenchRecognizer::Recognize(const DepthFrame& frame, int pooled) const {
  BenchRecognition out;
  auto t0 = std::chrono::steady_clock::now();
  // The readings above the bench and in front of what stood on it when it was set up.
  const std::vector<Eigen::Vector3f> thin = Foreground(frame, pooled);
  out.foreground_points = static_cast<int>(thin.size());
  const Eigen::Vector3f viewpoint = workbench_from_depth_.translation().cast<float>();
  auto cloud_of = [&](const std::vector<Eigen::Vector3f>& from, const std::vector<int>& idx) {
    Cloud c;
    c.timestamp_s = frame.timestamp_s;
    c.viewpoint = viewpoint;
    for (int i : idx) c.points.push_back(from[static_cast<size_t>(i)]);
    c.valid_in_region = static_cast<int>(c.points.size());
    return c;
  };
  // Objects, and crumbs: clusters too small to be one, kept to join the pieces of one between
  // which the sensor read little (a cover on its edge, its face seen almost edge on).
  std::vector<Cloud> objects;
  std::vector<char> crumb;
  for (const std::vector<int>& c : registration::EuclideanClusters(thin, o_.cluster_m, o_.min_crumb_points)) {
    objects.push_back(cloud_of(thin, c));
    crumb.push_back(static_cast<int>(c.size()) < o_.min_object_points);
  }
  out.clusters = static_cast<int>(std::count(crumb.begin(), crumb.end(), 0));
  out.segment_s = Since(t0);

  // Of a fit's points facing the sensor, the share it reads past (RecognitionOptions::
  // seen_through_m).
  const Pose depth_from_workbench = workbench_from_depth_.Inverse();
  auto through_at = [&](const registration::Model& m, const Pose& workbench_from_model) {
    const Pose depth_from_model = depth_from_workbench * workbench_from_model;
    const Eigen::Matrix3d rot = depth_from_model.RotationMatrix();
    const size_t n = m.points().size(), step = std::max<size_t>(1, n / 1500);
    int facing = 0, through = 0;
    for (size_t i = 0; i < n; i += step) {
      const Eigen::Vector3d p = depth_from_model * m.points()[i].cast<double>();
      // Facing it squarely enough to be read (not a face seen edge on: near its outline a
      // reading beside it is the bench behind).
      if (p.z() <= 0 || (rot * m.normals()[i].cast<double>()).dot(p) > -0.35 * p.norm()) continue;
      const Eigen::Vector2d px = k_.Project(p);
      const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
      if (u < 1 || v < 1 || u >= k_.width - 1 || v >= k_.height - 1) continue;
      ++facing;
      const uint16_t behind = static_cast<uint16_t>(std::min(65535.0, (p.z() + o_.seen_through_m) * 1000));
      bool past = true;
      for (int dv = -1; dv <= 1 && past; ++dv)
        for (int du = -1; du <= 1 && past; ++du) {
          const uint16_t r = frame.depth_mm[static_cast<size_t>(v + dv) * k_.width + (u + du)];
          past = r != 0 && r > behind;
        }
      through += past;
    }
    return facing ? static_cast<double>(through) / facing : 0.0;
  };
  // Each object: the part that explains the most of it, then the rest (split again) in turn.
  // `axes`: directions a part the same at every turn may lie along (the long side of each piece
  // of a union: a shaft's rod), tried beside the object's own principal directions.
  auto recognise = [&](const Cloud& object,
                       std::vector<RecognizedObject>* said,
                       const std::vector<Eigen::Vector3d>& axes) {
    const size_t first = said->size();
    std::deque<Cloud> work = {object};
    std::deque<int> depth = {0};  // parts found before in the object each came from
    while (!work.empty()) {
      Cloud cloud = std::move(work.front());
      work.pop_front();
      const int found_before = depth.front();
      depth.pop_front();
      const Eigen::AlignedBox3d box = BoxOf(cloud.points);
      const double extent = box.sizes().maxCoeff();
      auto t1 = std::chrono::steady_clock::now();
      registration::EstimateNormals(&cloud, o_.normal_radius_m, viewpoint);
      // Each part that could be this small or smaller, searched for (two at a time).
      // `dense`: by all their points, those in `again` only.
      auto search = [&](bool dense, const std::vector<char>& again) {
        std::vector<std::future<Fit>> jobs;
        for (size_t p = 0; p < parts_.size(); ++p) {
          if (dense && !again[p]) continue;
          const registration::Model* m = dense ? parts_[p].dense.get() : parts_[p].model.get();
          if (!m) continue;
          const Eigen::Vector3f side = m->bounds().sizes();
          if (side.minCoeff() > extent + o_.size_slack_m) continue;
          jobs.push_back(std::async(std::launch::async, [&, p, m, dense] {
            const AlignReport a = registration::AlignGlobal(*m, cloud, o_.search, o_.refine);
            const Judge judge = [&, p](const Pose& pose, Fit* g) { g->through = through_at(*parts_[p].model, pose); };
            Fit f = a.success && a.coverage >= 0 ? Explain(parts_[p], cloud, a, o_.explained_m, o_.beside_m) : Fit{};
            if (a.success && a.coverage >= 0) judge(a.target_from_model, &f);
            f.part = a.success && a.coverage >= 0 ? static_cast<int>(p) : -1;
            f.searched = static_cast<int>(p);
            f.report = a;
            auto consider = [&](Fit g) {
              if (g.part < 0 || Score(g, o_) <= Score(f, o_)) return;
              g.part = static_cast<int>(p);
              g.searched = static_cast<int>(p);
              f = std::move(g);
            };
            // A part that lies on the bench or a bin's floor, as it can rest there: the first in
            // an object, no larger than the part, and not found surely by its features.
            const bool sure = Score(f, o_) >= 1e6 && f.confidence >= o_.sure_confidence;
            if (!dense && !sure && !parts_[p].symmetry.continuous() && found_before == 0 &&
                extent <= m->bounds().sizes().norm() + o_.size_slack_m)
              consider(RestFit(parts_[p], cloud, o_, judge));
            if (!dense && parts_[p].symmetry.continuous())
              consider(AxisFit(parts_[p], cloud, o_, judge, found_before == 0 ? axes : std::vector<Eigen::Vector3d>{}));
            return f;
          }));
          if (jobs.size() % 2 == 0) jobs[jobs.size() - 2].wait();
        }
        std::vector<Fit> found;
        for (auto& j : jobs) found.push_back(j.get());
        return found;
      };
      // A fit that stands on something: the bench, the background (a bin's floor, the fixture),
      // or a part found before in the same object (a bearing on the housing's boss, a shaft in
      // it). Not floating: the first part found in an object rests on the bench or the
      // background. (Readings of the object itself under it are no proof: a finger is longer
      // and thicker than a bolt fitted into it, and its own readings lie under the bolt's end.)
      auto supported = [&](const Fit& f) {
        if (found_before > 0) return true;
        const KnownPart& part = parts_[static_cast<size_t>(f.part)];
        const Eigen::AlignedBox3d b = PosedBounds(*part.model, f.report.target_from_model);
        const double low = b.min().z();
        if (low <= o_.support_above_m) return true;  // on the bench
        if (support_w_ == 0) return false;
        const double lo = low - o_.support_above_m, hi = low + o_.support_below_m;
        const Eigen::Vector2d b0 = b.min().head<2>() - Eigen::Vector2d::Constant(o_.beside_m);
        const Eigen::Vector2d b1 = b.max().head<2>() + Eigen::Vector2d::Constant(o_.beside_m);
        const double cell = o_.support_cell_m;
        const int x0 = std::max(0, static_cast<int>((b0.x() - support_origin_.x()) / cell));
        const int y0 = std::max(0, static_cast<int>((b0.y() - support_origin_.y()) / cell));
        const int x1 = std::min(support_w_ - 1, static_cast<int>((b1.x() - support_origin_.x()) / cell));
        const int y1 = std::min(support_h_ - 1, static_cast<int>((b1.y() - support_origin_.y()) / cell));
        for (int y = y0; y <= y1; ++y) {
          for (int x = x0; x <= x1; ++x) {
            const size_t c = static_cast<size_t>(y) * support_w_ + x;
            if (support_lo_[c] <= hi && support_hi_[c] >= lo) return true;
          }
        }
        return false;
      };
      // The best: the most readings explained, weighted by how sure.
      auto pick = [&](const std::vector<Fit>& found) {
        int i_best = -1;
        double best_score = 0;
        for (size_t i = 0; i < found.size(); ++i) {
          const Fit& f = found[i];
          if (!Takeable(f, o_) || !supported(f)) continue;
          const double score = f.count * f.confidence;
          if (score > best_score) i_best = static_cast<int>(i), best_score = score;
        }
        // A fit that explains all of the object, with nothing beside it and nothing seen
        // through, before one that does not and is as sure (within `min_margin`): a bracket on
        // its side before a bolt fitted along its leg's edge.
        if (i_best >= 0 && !Whole(found[static_cast<size_t>(i_best)])) {
          const Fit& b = found[static_cast<size_t>(i_best)];
          int i_whole = -1;
          for (size_t i = 0; i < found.size(); ++i) {
            const Fit& f = found[i];
            if (!Whole(f) || !Takeable(f, o_) || !supported(f) || f.confidence <= b.confidence - o_.min_margin ||
                5 * f.count < 4 * b.count)
              continue;
            if (i_whole < 0 || f.count * f.confidence > found[static_cast<size_t>(i_whole)].count *
                                                            found[static_cast<size_t>(i_whole)].confidence)
              i_whole = static_cast<int>(i);
          }
          if (i_whole >= 0) i_best = i_whole;
        }
        return i_best;
      };
      std::vector<Fit> fits = search(false, {});
      int best = pick(fits);
      // Unsure, or nothing: the parts not found by their salient points, or found unsure,
      // searched for again by all their points (a flat bracket's two ISS keypoints find nothing,
      // and a shaft fitted onto its plate would be named).
      if (best < 0 || fits[static_cast<size_t>(best)].confidence < o_.sure_confidence) {
        std::vector<char> again(parts_.size(), 0);
        for (const Fit& f : fits)
          again[static_cast<size_t>(f.searched)] = f.part < 0 || f.confidence < o_.sure_confidence;
        std::vector<Fit> more = search(true, again);
        for (Fit& f : more) fits.push_back(std::move(f));
        best = pick(fits);
      }
      out.search_s += Since(t1);
      auto t2 = std::chrono::steady_clock::now();
      RecognizedObject o;
      o.box = box;
      o.points = static_cast<int>(cloud.points.size());
      if (best < 0) {
        // Nothing fits: unknown, unless it is stray readings (too few, or spread too thin) or the
        // scatter left round a part found in this object.
        const double cells = std::max(1.0, box.sizes().x() * box.sizes().y() / (o_.voxel_m * o_.voxel_m));
        const bool stray = o.points < o_.min_unknown_points || o.points < o_.min_unknown_fill * cells;
        if (!stray && (found_before == 0 || o.points >= 2 * o_.min_object_points)) {
          std::ostringstream os;
          os << Describe(box, o.points) << ", and none of the " << parts_.size() << " parts fits them";
          double conf = 0;
          int beside = 0;
          double through = 0;
          for (const Fit& f : fits) {
            if (f.part >= 0 && f.confidence > conf)
              conf = f.confidence, o.runner_up = parts_[static_cast<size_t>(f.part)].name, beside = f.beside,
              through = f.through;
          }
          o.runner_up_confidence = conf;
          if (!o.runner_up.empty())
            os << " (the best: the " << o.runner_up << " at " << std::lround(100 * conf) << " %, " << beside
               << " readings beside it that it does not explain, " << std::lround(100 * through)
               << " % of it seen through)";
          o.reason = os.str();
          said->push_back(o);
        }
        out.decide_s += Since(t2);
        continue;
      }
      Fit& b = fits[static_cast<size_t>(best)];
      const KnownPart& part = parts_[static_cast<size_t>(b.part)];
      // A part with lookalike turns (a cover whose breather is off its middle): the search settles
      // on any of them, so each is fitted from there and the one that explains the most is kept;
      // when it wins by too little, which way round it lies is not known.
      double turn_margin = 1;
      if (!part.symmetry.lookalike_deg.empty()) {
        int second = -1;
        for (double deg : part.symmetry.lookalike_deg) {
          const Pose from = TurnedAboutMiddle(b.report.target_from_model, *part.model, deg);
          const AlignReport alt = registration::RefineIcp(*part.model, cloud, from, o_.refine, o_.search);
          if (!alt.success || alt.coverage < 0) continue;
          Fit f = Explain(part, cloud, alt, o_.explained_m, o_.beside_m);
          f.part = b.part;
          f.through = through_at(*part.model, alt.target_from_model);
          if (f.through > o_.max_seen_through) continue;
          if (f.count > b.count) {
            second = std::max(second, b.count);
            b = std::move(f);
          } else {
            second = std::max(second, f.count);
          }
        }
        if (second >= 0) turn_margin = static_cast<double>(b.count - second) / std::max(1, b.count);
      }
      o.part = part.name;
      o.workbench_from_part = b.report.target_from_model;
      o.confidence = b.confidence;
      o.inlier_fraction = b.report.inlier_fraction;
      o.coverage = b.report.coverage;
      o.rmse_m = b.report.rmse_m;
      o.turn_ambiguous = part.symmetry.order != 1 || turn_margin < o_.min_turn_margin;
      o.points = b.count;
      // The runner-up: another part's fit on most of the same readings.
      const Fit* other = nullptr;
      for (const Fit& f : fits) {
        if (f.part < 0 || f.part == b.part) continue;
        int both = 0;
        for (size_t i = 0; i < f.explained.size(); ++i) both += f.explained[i] && b.explained[i];
        if (2 * both < b.count) continue;
        if (!other || f.confidence * f.count > other->confidence * other->count) other = &f;
      }
      std::ostringstream os;
      os.setf(std::ios::fixed);
      os.precision(2);
      os << "the " << part.name << ": " << b.count << " readings (" << b.beside << " beside), confidence "
         << b.confidence << " (inliers " << b.report.inlier_fraction << ", coverage " << b.report.coverage << ", rmse "
         << 1000 * b.report.rmse_m << " mm, seen through " << b.through << ")";
      if (other) {
        o.runner_up = parts_[static_cast<size_t>(other->part)].name;
        o.runner_up_confidence = other->confidence;
        os << "; the " << o.runner_up << " fits at " << other->confidence;
      }
      // Not when the best explains all of the object and the other does not (a bracket on its
      // side, the bearing fitted to its gusset and a leg's edge).
      const bool ambiguous = other && Takeable(*other, o_) && other->confidence > b.confidence - o_.min_margin &&
                             5 * other->count >= 4 * b.count && !(Whole(b) && !Whole(*other));
      o.kind = ambiguous ? RecognizedObject::Kind::kAmbiguous : RecognizedObject::Kind::kPart;
      if (ambiguous) os << ": too near to tell them apart";
      if (turn_margin < o_.min_turn_margin) os << "; which way round it lies cannot be told";
      o.reason = os.str();
      // The part's readings' box.
      o.box = Eigen::AlignedBox3d();
      std::vector<int> rest;
      for (size_t i = 0; i < cloud.points.size(); ++i) {
        if (b.explained[i])
          o.box.extend(cloud.points[i].cast<double>());
        else
          rest.push_back(static_cast<int>(i));
      }
      said->push_back(o);
      // What the part does not explain: the object's other parts, a hand holding it, scatter.
      if (found_before + 1 < o_.max_parts_per_object && static_cast<int>(rest.size()) >= o_.min_object_points) {
        const Cloud left = cloud_of(cloud.points, rest);
        for (const std::vector<int>& c :
             registration::EuclideanClusters(left.points, o_.cluster_m, o_.min_object_points)) {
          work.push_back(cloud_of(left.points, c));
          depth.push_back(found_before + 1);
        }
      }
      out.decide_s += Since(t2);
    }
    // The parts found must explain the object, but for a hand over them: what is left, more than a
    // quarter of it, makes them pieces of something bigger that only look like them (a bolt in a
    // spanner's handle, a bearing in a fist).
    auto t3 = std::chrono::steady_clock::now();
    int explained = 0;
    double top = -1;
    for (size_t i = first; i < said->size(); ++i) {
      if ((*said)[i].kind == RecognizedObject::Kind::kUnknown) continue;
      explained += (*said)[i].points;
      top = std::max(top, (*said)[i].box.max().z());
    }
    if (explained > 0) {
      int above = 0;
      for (const Eigen::Vector3f& p : object.points) above += p.z() > top + o_.beside_m;
      const int rest = static_cast<int>(object.points.size()) - explained - above;
      if (rest > o_.max_unexplained * static_cast<double>(object.points.size())) {
        for (size_t i = first; i < said->size(); ++i) {
          RecognizedObject& x = (*said)[i];
          if (x.kind == RecognizedObject::Kind::kUnknown) continue;
          if (x.coverage >= o_.complete_fit && x.inlier_fraction >= o_.complete_fit) continue;
          std::ostringstream os;
          os << "the " << x.part << " fits " << x.points << " of its " << object.points.size() << " readings, but "
             << std::lround(100.0 * rest / object.points.size()) << " % of them are something else (" << x.reason
             << ")";
          x.runner_up = x.part, x.runner_up_confidence = x.confidence;
          x.kind = RecognizedObject::Kind::kUnknown;
          x.reason = os.str();
        }
      }
    }
    out.decide_s += Since(t3);
  };
  std::vector<std::vector<RecognizedObject>> per(objects.size());
  for (size_t i = 0; i < objects.size(); ++i)
    if (!crumb[i]) recognise(objects[i], &per[i], {});

  // An object the split cut in two where the sensor read nothing between (a cover lying tilted
  // upside down or on its edge, a shaft on its gear's rim with the gear's face too oblique to
  // read: its rod named a bolt, its gear a bearing): two near each other, searched again as one.
  // The pair is tried when one of them has something unknown in it, or when the two together are
  // no bigger than a part. The union is kept when nothing in it is unknown and its parts explain
  // more of it than theirs did apart, or as much (nine tenths) with fewer parts: one shaft rather
  // than a bolt and a bearing end to end. A union kept is tried again with its neighbours (a gear
  // read in two pieces, then the rod).
  auto explained = [](const std::vector<RecognizedObject>& v) {
    int n = 0;
    for (const RecognizedObject& o : v) n += o.kind == RecognizedObject::Kind::kUnknown ? 0 : o.points;
    return n;
  };
  auto has_unknown = [](const std::vector<RecognizedObject>& v) {
    return std::any_of(
        v.begin(), v.end(), [](const RecognizedObject& o) { return o.kind == RecognizedObject::Kind::kUnknown; });
  };
  double largest = 0;
  for (const KnownPart& p : parts_) largest = std::max(largest, static_cast<double>(p.model->bounds().sizes().norm()));
  std::vector<Eigen::AlignedBox3d> boxes;
  for (const Cloud& c : objects) boxes.push_back(BoxOf(c.points));
  std::vector<char> gone(objects.size(), 0);
  auto gap_between = [&](size_t i, size_t j) {
    return (boxes[i].min() - boxes[j].max()).cwiseMax(boxes[j].min() - boxes[i].max()).cwiseMax(0.0).norm();
  };
  // Searched again as one: kept when nothing in it is unknown and its parts explain more of it
  // than the pieces' did apart, or as much (nine tenths) with fewer parts.
  auto try_union = [&](const std::vector<size_t>& pieces) {
    Cloud all = objects[pieces[0]];
    int apart = 0;
    size_t said_apart = 0;
    std::vector<Eigen::Vector3d> axes;
    for (size_t k = 0; k < pieces.size(); ++k) {
      const Cloud& piece = objects[pieces[k]];
      if (k > 0) all.points.insert(all.points.end(), piece.points.begin(), piece.points.end());
      apart += explained(per[pieces[k]]);
      said_apart += per[pieces[k]].size();
      if (crumb[pieces[k]]) continue;
      // The piece's long side, where it has one.
      Eigen::Vector3d mean;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig = Spread(piece.points, &mean);
      if (eig.eigenvalues()(2) > 4 * eig.eigenvalues()(1)) axes.push_back(eig.eigenvectors().col(2));
    }
    all.valid_in_region = static_cast<int>(all.points.size());
    std::vector<RecognizedObject> one;
    recognise(all, &one, axes);
    const bool fewer = one.size() < said_apart && 10 * explained(one) >= 9 * apart;
    if (has_unknown(one) || (explained(one) <= apart && !fewer)) return false;
    per[pieces[0]] = std::move(one);
    objects[pieces[0]] = std::move(all);
    boxes[pieces[0]] = BoxOf(objects[pieces[0]].points);
    crumb[pieces[0]] = 0;
    for (size_t k = 1; k < pieces.size(); ++k) per[pieces[k]].clear(), gone[pieces[k]] = 1;
    return true;
  };
  // Three pieces or more, each within `reach` of the next, no bigger together than a part (a gear
  // read in two pieces beside its rod), of those `member` admits: searched again as one.
  std::set<std::vector<size_t>> groups_tried;  // each once: the second reach may make the same group
  auto try_groups = [&](double reach, const std::function<bool(size_t)>& member) {
    std::vector<size_t> root(objects.size());
    for (size_t i = 0; i < root.size(); ++i) root[i] = i;
    std::function<size_t(size_t)> find = [&](size_t i) { return root[i] == i ? i : root[i] = find(root[i]); };
    for (size_t i = 0; i < objects.size(); ++i)
      for (size_t j = i + 1; j < objects.size(); ++j)
        if (member(i) && member(j) && gap_between(i, j) < reach) root[find(j)] = find(i);
    std::map<size_t, std::vector<size_t>> groups;
    for (size_t i = 0; i < objects.size(); ++i)
      if (member(i)) groups[find(i)].push_back(i);
    for (const auto& [r, g] : groups) {
      const size_t whole = static_cast<size_t>(std::count_if(g.begin(), g.end(), [&](size_t i) { return !crumb[i]; }));
      if (g.size() < 3 || whole < 2) continue;
      Eigen::AlignedBox3d b;
      for (size_t i : g) b.extend(boxes[i]);
      if (b.sizes().norm() <= largest && groups_tried.insert(g).second) try_union(g);
    }
  };
  try_groups(o_.merge_m, [&](size_t i) { return !gone[i]; });
  // Then pieces of which nothing was found surely (crumbs, stray readings, parts under
  // `sure_confidence`), farther apart: a cover on its edge, its face seen almost edge on, reads as
  // strips of its rim named a bolt and a bearing.
  try_groups(o_.weak_merge_m, [&](size_t i) {
    return !gone[i] && std::all_of(per[i].begin(), per[i].end(), [&](const RecognizedObject& x) {
      return x.kind == RecognizedObject::Kind::kPart && x.confidence < o_.sure_confidence;
    });
  });
  std::set<std::array<size_t, 2>> tried;
  for (bool again = true; again;) {
    again = false;
    std::vector<std::pair<double, std::array<size_t, 2>>> near;
    for (size_t i = 0; i < objects.size(); ++i) {
      for (size_t j = i + 1; j < objects.size(); ++j) {
        if (gone[i] || gone[j] || crumb[i] || crumb[j] || (per[i].empty() && per[j].empty()) || tried.count({i, j}))
          continue;
        const double gap = gap_between(i, j);
        if (gap >= o_.merge_m) continue;
        const bool unknown = has_unknown(per[i]) || has_unknown(per[j]);
        if (!unknown && boxes[i].merged(boxes[j]).sizes().norm() > largest) continue;
        near.push_back({gap, {i, j}});
      }
    }
    std::sort(near.begin(), near.end());
    for (const auto& [gap, ij] : near) {
      const auto [i, j] = ij;
      tried.insert(ij);
      if (!try_union({i, j})) continue;
      for (auto t = tried.begin(); t != tried.end();) t = (*t)[0] == i || (*t)[1] == i ? tried.erase(t) : std::next(t);
      again = true;
      break;
    }
  }
  for (std::vector<RecognizedObject>& v : per)
    for (RecognizedObject& o : v) out.objects.push_back(std::move(o));
  return out;
}

}  // namespace sar::tracking
