#include <pcl/features/normal_3d_omp.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include "internal.h"
#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar::registration {

const OptionTable<PreprocessOptions>& PreprocessOptions::Table() {
  using O = PreprocessOptions;
  static const OptionTable<O> table =
      OptionTable<O>()
          .Custom("region_min", [](const YamlNode& n, O* o) { o->region.min() = n.AsVector3(); })
          .Custom("region_max", [](const YamlNode& n, O* o) { o->region.max() = n.AsVector3(); })
          .Add("target_points", &O::target_points, Range::AtLeast(50))
          .Add("normal_radius_m", &O::normal_radius_m, Range::Above(0))
          .Add("edge_erosion_px", &O::edge_erosion_px, Range::AtLeast(0))
          .Add("flying_pixel_neighbours", &O::flying_pixel_neighbours, Range::Between(0, 8))
          .Add("flying_pixel_m", &O::flying_pixel_m, Range::Above(0))
          .Add("edge_jump_mm", &O::edge_jump_mm, Range::AtLeast(0))
          .Rule([](const O& o) {
            return o.region.isEmpty() ? "the region is empty: region_max must be above region_min on every axis" : "";
          });
  return table;
}
bool PreprocessOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void PreprocessOptions::Check() const { Table().Check(*this); }

const OptionTable<AlignOptions>& AlignOptions::Table() {
  using O = AlignOptions;
  static const OptionTable<O> table =
      OptionTable<O>()
          .Add("max_iterations", &O::max_iterations, Range::AtLeast(1))
          .Add("correspondences_per_point", &O::correspondences_per_point, Range::AtLeast(1))
          .Add("edge_similarity", &O::edge_similarity, Range::Inside(0, 1))
          .Add("inlier_distance_m", &O::inlier_distance_m, Range::Above(0))
          .Add("min_inlier_fraction", &O::min_inlier_fraction, Range::AboveUpTo(0, 1))
          .Add("max_rmse_m", &O::max_rmse_m, Range::Above(0))
          .Add("score_points", &O::score_points, Range::AtLeast(10))
          .Add("early_stop_fraction", &O::early_stop_fraction, Range::AboveUpTo(0, 1))
          .Add("occluder_gap_m", &O::occluder_gap_m, Range::AtLeast(0))
          .Add("score_margin_m", &O::score_margin_m, Range::AtLeast(0));
  return table;
}
bool AlignOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void AlignOptions::Check() const { Table().Check(*this); }

const OptionTable<IcpOptions>& IcpOptions::Table() {
  using O = IcpOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("point_to_plane", &O::point_to_plane)
                                          .Add("max_distance_m", &O::max_distance_m, Range::Above(0))
                                          .Add("max_iterations", &O::max_iterations, Range::AtLeast(1))
                                          .Add("converged_m", &O::converged_m, Range::Above(0))
                                          .Add("inlier_distance_m", &O::inlier_distance_m, Range::Above(0))
                                          .Add("symmetric_weight", &O::symmetric_weight, Range::AtLeast(0))
                                          .Add("symmetric_distance_m", &O::symmetric_distance_m, Range::Above(0))
                                          .Add("symmetric_points", &O::symmetric_points, Range::AtLeast(0))
                                          .Add("max_incidence_deg", &O::max_incidence_deg, Range::AboveUpTo(0, 90))
                                          .Add("planar", &O::planar)
                                          .Add("min_eigen_ratio", &O::min_eigen_ratio, Range::Between(0, 1))
                                          .Add("robust_scale_m", &O::robust_scale_m, Range::AtLeast(0));
  return table;
}
bool IcpOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void IcpOptions::Check() const { Table().Check(*this); }

Eigen::Isometry3d Rigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  Eigen::Matrix3Xd a(3, src.size()), b(3, dst.size());
  for (size_t i = 0; i < src.size(); ++i)
    a.col(static_cast<Eigen::Index>(i)) = src[i], b.col(static_cast<Eigen::Index>(i)) = dst[i];
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.matrix() = Eigen::umeyama(a, b, false);
  return t;
}

Preprocessor::Preprocessor(const PinholeCamera& k, const Pose& target_from_depth, PreprocessOptions options)
    : k_(k), target_from_depth_(target_from_depth), options_(options) {
  options_.Check();
  rays_ = k_.PixelRays();
}

Cloud Preprocessor::Run(const DepthFrame& f) const {
  Cloud s;
  s.timestamp_s = f.timestamp_s;
  if (f.width != k_.width || f.height != k_.height || f.depth_mm.size() != rays_.size())
    return s;  // a frame of another sensor
  const Eigen::Matrix3f r = target_from_depth_.RotationMatrix().cast<float>();
  const Eigen::Vector3f t = target_from_depth_.translation().cast<float>();
  const Eigen::AlignedBox3f region = options_.region.cast<float>();
  std::vector<Eigen::Vector3f> in;
  // Readings next to a depth jump are unreliable ("flying pixels": a structured-light sensor's
  // reading may come from the neighbouring surface); they bias ICP towards the silhouette.
  const int w = f.width, h = f.height, er = options_.edge_erosion_px;
  auto near_jump = [&](int x, int y, uint16_t mm) {
    for (int dy = -er; dy <= er; ++dy) {
      for (int dx = -er; dx <= er; ++dx) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= w || ny >= h) return true;
        const uint16_t n = f.depth_mm[static_cast<size_t>(ny) * w + nx];
        if (n == 0 || std::abs(static_cast<int>(n) - static_cast<int>(mm)) > options_.edge_jump_mm) return true;
      }
    }
    return false;
  };
  for (size_t i = 0; i < rays_.size(); ++i) {
    const uint16_t mm = f.depth_mm[i];
    if (mm == 0 || rays_[i].z() == 0) continue;
    if (er > 0 && near_jump(static_cast<int>(i % w), static_cast<int>(i / w), mm)) continue;
    if (options_.flying_pixel_neighbours > 0 && IsFlyingPixel(f,
                                                              static_cast<int>(i % w),
                                                              static_cast<int>(i / w),
                                                              options_.flying_pixel_neighbours,
                                                              options_.flying_pixel_m))
      continue;
    const Eigen::Vector3f p = r * (rays_[i] * (mm * 0.001f)) + t;
    if (p.allFinite() && region.contains(p)) in.push_back(p);
  }
  s.viewpoint = t;
  s.valid_in_region = static_cast<int>(in.size());
  if (in.empty()) return s;
  // Voxel size for about target_points: start from the area the points cover, adjust twice.
  double leaf = 0.004;
  std::vector<int> keep;
  for (int k = 0; k < 4; ++k) {
    keep = VoxelSubsample(in, leaf);
    const double ratio = static_cast<double>(keep.size()) / options_.target_points;
    if (ratio > 0.85 && ratio < 1.2) break;
    leaf *= std::sqrt(std::clamp(ratio, 0.25, 4.0));
  }
  s.points.reserve(keep.size());
  for (int i : keep) s.points.push_back(in[i]);
  return s;
}

void EstimateNormals(Cloud* cloud, double radius, const Eigen::Vector3f& viewpoint) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr pc(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : cloud->points) pc->push_back({p.x(), p.y(), p.z()});
  pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne;
  ne.setNumberOfThreads(2);
  ne.setInputCloud(pc);
  ne.setRadiusSearch(radius);
  ne.setViewPoint(viewpoint.x(), viewpoint.y(), viewpoint.z());
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  cloud->normals.resize(cloud->points.size());
  for (size_t i = 0; i < normals.size(); ++i) {
    Eigen::Vector3f n(normals[i].normal_x, normals[i].normal_y, normals[i].normal_z);
    cloud->normals[i] = n.allFinite() ? n : Eigen::Vector3f::UnitZ();
  }
}

const char* ToString(AlignOutcome outcome) {
  switch (outcome) {
    case AlignOutcome::kAccepted:
      return "accepted";
    case AlignOutcome::kNoPoints:
      return "no points";
    case AlignOutcome::kNoMatches:
      return "no matches";
    case AlignOutcome::kTooFewInliers:
      return "too few inliers";
    case AlignOutcome::kRmseTooHigh:
      return "rmse too high";
    case AlignOutcome::kInadmissible:
      return "inadmissible";
  }
  return "?";
}

const char* ToString(IcpStop stop) {
  switch (stop) {
    case IcpStop::kNotRun:
      return "not run";
    case IcpStop::kConverged:
      return "converged";
    case IcpStop::kIterationLimit:
      return "iteration limit";
    case IcpStop::kTooFewCorrespondences:
      return "too few correspondences";
  }
  return "?";
}

namespace {

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Whether the model's surface lies behind q (model frame), at least `gap` further along the ray
// from the sensor at `eye` through q: q is then something between the sensor and the part. The
// ray is marched by the distance to the nearest model point (a lower bound on the distance to
// the sampled surface, less `hit`: the model points' spacing), through the model's bounds.
bool InFrontOfModel(const Model& model, const Eigen::Vector3f& q, const Eigen::Vector3f& eye, float gap, float hit) {
  const Eigen::Vector3f u = (q - eye).normalized();
  const Eigen::AlignedBox3f b = model.bounds();
  const float reach = (q - b.center()).norm() + 0.5f * b.diagonal().norm();
  for (float t = gap; t < reach;) {
    const Eigen::Vector3f p = q + t * u;
    const int n = model.Nearest(p);
    if (n < 0) {  // outside the model's grid: a step of its margin's order
      t += 0.01f;
      continue;
    }
    const float d = (p - model.points()[n]).norm();
    if (d <= hit) return true;
    t += std::max(d - hit, 0.5f * hit);
  }
  return false;
}

// Inlier fraction and RMSE of the scene under target_from_model. With `occluder_gap` > 0 and the
// scene's viewpoint, a point that is no inlier and lies that far or more in front of the model
// (AlignOptions::occluder_gap_m) is left out of the fraction; with `margin` > 0, so is a point
// beyond the model's bounding box grown by it (AlignOptions::score_margin_m).
void Score(const Model& model,
           const Cloud& scene,
           const Eigen::Isometry3d& target_from_model,
           double inlier_distance,
           AlignReport* r,
           double occluder_gap = 0,
           double margin = 0) {
  const Eigen::Isometry3f model_from_target = target_from_model.inverse().cast<float>();
  const float d2max = static_cast<float>(inlier_distance * inlier_distance);
  const bool occluders = occluder_gap > 0 && scene.viewpoint.allFinite();
  const Eigen::Vector3f eye = model_from_target * scene.viewpoint;
  // The model points' spacing, about: its samples spread over the surface the sensor can see.
  const float hit = occluders ? std::max(static_cast<float>(inlier_distance),
                                         0.6f * model.bounds().diagonal().norm() /
                                             std::sqrt(static_cast<float>(std::max<size_t>(model.points().size(), 1))))
                              : 0.0f;
  Eigen::AlignedBox3f near = model.bounds();
  near.min() -= Eigen::Vector3f::Constant(static_cast<float>(margin));
  near.max() += Eigen::Vector3f::Constant(static_cast<float>(margin));
  int inliers = 0, in_front = 0, outside = 0;
  double sum = 0;
  for (const auto& s : scene.points) {
    const Eigen::Vector3f q = model_from_target * s;
    if (margin > 0 && !near.contains(q)) {
      ++outside;
      continue;
    }
    const int n = model.Nearest(q);
    const float d2 = n >= 0 ? (q - model.points()[n]).squaredNorm() : std::numeric_limits<float>::infinity();
    if (d2 <= d2max) {
      ++inliers, sum += d2;
    } else if (occluders && InFrontOfModel(model, q, eye, static_cast<float>(occluder_gap), hit)) {
      ++in_front;
    }
  }
  const size_t counted = scene.points.size() - static_cast<size_t>(in_front + outside);
  r->inlier_fraction = counted == 0 ? 0 : static_cast<double>(inliers) / counted;
  r->scored_points = static_cast<int>(counted);
  r->occluder_fraction = scene.points.empty() ? 0 : static_cast<double>(in_front) / scene.points.size();
  r->outside_fraction = scene.points.empty() ? 0 : static_cast<double>(outside) / scene.points.size();
  r->rmse_m = inliers ? std::sqrt(sum / inliers) : 0;
}

void Accept(const AlignOptions& a, AlignReport* r) {
  r->outcome = r->inlier_fraction < a.min_inlier_fraction ? AlignOutcome::kTooFewInliers
               : r->rmse_m > a.max_rmse_m                 ? AlignOutcome::kRmseTooHigh
                                                          : AlignOutcome::kAccepted;
  r->success = r->outcome == AlignOutcome::kAccepted;
  if (!r->success) {
    char buf[160];
    std::snprintf(buf,
                  sizeof buf,
                  "%s: %.0f %% of the scene points fit the model (need %.0f %%), RMSE %.1f mm (max %.1f)",
                  r->outcome == AlignOutcome::kTooFewInliers ? "too few inliers" : "RMSE too high",
                  100 * r->inlier_fraction,
                  100 * a.min_inlier_fraction,
                  1000 * r->rmse_m,
                  1000 * a.max_rmse_m);
    r->reason = buf;
  }
}

Eigen::Matrix3d SkewSymmetric(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Scene points bucketed in cubes of `cell`: the nearest scene point within `cell` of a query is
// in the 27 cubes around it.
class SceneGrid {
 public:
  SceneGrid(const std::vector<Eigen::Vector3f>& points, float cell) : points_(points), cell_(cell) {
    Eigen::AlignedBox3f box;
    for (const auto& p : points) box.extend(p);
    origin_ = box.min() - Eigen::Vector3f::Constant(cell);
    dims_ = ((box.sizes() + Eigen::Vector3f::Constant(2 * cell)) / cell).array().ceil().cast<int>().max(1);
    start_.assign(static_cast<size_t>(dims_.prod()) + 1, 0);
    std::vector<int> cell_of(points.size());
    for (size_t i = 0; i < points.size(); ++i) ++start_[(cell_of[i] = Cell(points[i])) + 1];
    for (size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    index_.resize(points.size());
    std::vector<int> fill(start_.begin(), start_.end() - 1);
    for (size_t i = 0; i < points.size(); ++i) index_[fill[cell_of[i]]++] = static_cast<int>(i);
  }
  /// Nearest point within `cell` of q (the cloud's frame), or -1.
  int Nearest(const Eigen::Vector3f& q) const {
    const Eigen::Vector3f g = (q - origin_) / cell_;
    const int cx = static_cast<int>(std::floor(g.x())), cy = static_cast<int>(std::floor(g.y())),
              cz = static_cast<int>(std::floor(g.z()));
    int best = -1;
    float best_d2 = cell_ * cell_;
    for (int z = std::max(cz - 1, 0); z <= std::min(cz + 1, dims_.z() - 1); ++z) {
      for (int y = std::max(cy - 1, 0); y <= std::min(cy + 1, dims_.y() - 1); ++y) {
        for (int x = std::max(cx - 1, 0); x <= std::min(cx + 1, dims_.x() - 1); ++x) {
          const int c = (z * dims_.y() + y) * dims_.x() + x;
          for (int k = start_[c]; k < start_[c + 1]; ++k) {
            const float d2 = (points_[index_[k]] - q).squaredNorm();
            if (d2 < best_d2) best_d2 = d2, best = index_[k];
          }
        }
      }
    }
    return best;
  }

 private:
  int Cell(const Eigen::Vector3f& p) const {
    const Eigen::Vector3i c = ((p - origin_) / cell_).array().floor().cast<int>().max(0).min(dims_.array() - 1);
    return (c.z() * dims_.y() + c.y()) * dims_.x() + c.x();
  }
  const std::vector<Eigen::Vector3f>& points_;
  float cell_;
  Eigen::Vector3f origin_;
  Eigen::Vector3i dims_;
  std::vector<int> start_, index_;
};

// Fraction of the model points facing the sensor that have a scene point within `grid`'s cell:
// a fit that explains the scene but leaves part of the model unseen is a wrong twin.
double Coverage(const Model& model,
                const SceneGrid& grid,
                const Eigen::Isometry3d& target_from_model,
                const Eigen::Vector3f& viewpoint,
                float cos_seen) {
  const auto& mp = model.points();
  const auto& mn = model.normals();
  const Eigen::Isometry3f target_from_model_f = target_from_model.cast<float>();
  const Eigen::Vector3f eye = target_from_model_f.inverse() * viewpoint;
  int seen = 0, covered = 0;
  for (size_t i = 0; i < mp.size(); ++i) {
    const Eigen::Vector3f to_eye = eye - mp[i];
    if (mn[i].dot(to_eye) < cos_seen * to_eye.norm()) continue;
    ++seen;
    if (grid.Nearest(target_from_model_f * mp[i]) >= 0) ++covered;
  }
  return seen ? static_cast<double>(covered) / seen : 0;
}

// The symmetric term's pairs: model points facing the sensor (a stride of them, at most about
// `max_points`; 0: all), each with its nearest scene point within the grid's cell.
std::vector<std::array<int, 2>> SeenModelPairs(const Model& model,
                                               const Cloud& scene,
                                               const SceneGrid& grid,
                                               const Eigen::Isometry3f& model_from_target,
                                               float cos_seen,
                                               int max_points) {
  const auto& mp = model.points();
  const auto& mn = model.normals();
  std::vector<std::array<int, 2>> pairs;  // model point, scene point
  const Eigen::Isometry3f target_from_model_f = model_from_target.inverse();
  const Eigen::Vector3f eye = model_from_target * scene.viewpoint;  // the sensor in the model frame
  // The model's points are in random order: a stride is a random subset.
  const size_t stride = max_points > 0 ? std::max<size_t>(1, mp.size() / max_points) : 1;
  for (size_t i = 0; i < mp.size(); i += stride) {
    const Eigen::Vector3f to_eye = eye - mp[i];
    if (mn[i].dot(to_eye) < cos_seen * to_eye.norm()) continue;
    const int n = grid.Nearest(target_from_model_f * mp[i]);
    if (n >= 0) pairs.push_back({static_cast<int>(i), n});
  }
  return pairs;
}

// The cloud-to-model term of one iteration: normal equations (upper triangle) for point to
// plane, or the point pairs for point to point.
struct CloudToModel {
  Matrix6d h = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  std::vector<Eigen::Vector3d> src, dst;
  int used = 0;
};

CloudToModel CloudToModelTerm(const Model& model,
                              const Cloud& scene,
                              const Eigen::Isometry3f& model_from_target,
                              const IcpOptions& o) {
  const auto& mp = model.points();
  const auto& mn = model.normals();
  const float dmax2 = static_cast<float>(o.max_distance_m * o.max_distance_m);
  CloudToModel t;
  for (const auto& s : scene.points) {
    const Eigen::Vector3f q = model_from_target * s;
    const int n = model.Nearest(q);
    if (n < 0) continue;
    const Eigen::Vector3f d = q - mp[n];
    if (d.squaredNorm() > dmax2) continue;
    ++t.used;
    if (o.point_to_plane) {
      const Eigen::Vector3d nd = mn[n].cast<double>();
      const Vector6d j = PointToPlaneJacobian(q.cast<double>(), nd);
      const double r = nd.dot(d.cast<double>());
      // Geman-McClure weights: readings far off the surface (a neighbour's depth at an edge)
      // pull less than those on it.
      const double sr = r / o.robust_scale_m;
      const double wgt = o.robust_scale_m > 0 ? 1.0 / ((1 + sr * sr) * (1 + sr * sr)) : 1.0;
      t.h.selfadjointView<Eigen::Upper>().rankUpdate(j, wgt);
      t.g += wgt * j * r;
    } else {
      t.src.push_back(q.cast<double>());
      t.dst.push_back(mp[n].cast<double>());
    }
  }
  return t;
}

// The update q' = exp([w]x) q + t solving h delta = -g.
// The Gauss-Newton step of the linearised system h delta = -g (delta: rotation, then translation,
// in the model frame). Planar: only rz, tx, ty move. Directions the system constrains weakly (an
// eigenvalue under min_eigen_ratio times the largest, rotations scaled by the part's half size
// `extent` so that both are metres) do not move: the prediction holds them.
Eigen::Isometry3d UpdateFrom(const Matrix6d& h, const Vector6d& g, bool planar, double min_eigen_ratio, double extent) {
  std::vector<int> dofs = planar ? std::vector<int>{2, 3, 4} : std::vector<int>{0, 1, 2, 3, 4, 5};
  const int n = static_cast<int>(dofs.size());
  Eigen::MatrixXd hs(n, n);
  Eigen::VectorXd gs(n), scale(n);
  for (int a = 0; a < n; ++a) scale(a) = dofs[a] < 3 ? std::max(extent, 1e-3) : 1.0;
  for (int a = 0; a < n; ++a) {
    gs(a) = g(dofs[a]) / scale(a);
    for (int b = 0; b < n; ++b) hs(a, b) = h(dofs[a], dofs[b]) / (scale(a) * scale(b));
  }
  Eigen::VectorXd step = Eigen::VectorXd::Zero(n);
  if (min_eigen_ratio > 0) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(hs);
    const double top = es.eigenvalues().maxCoeff();
    for (int k = 0; k < n; ++k) {
      const double l = es.eigenvalues()(k);
      if (l > 1e-12 && l >= min_eigen_ratio * top)
        step -= es.eigenvectors().col(k) * (es.eigenvectors().col(k).dot(gs) / l);
    }
  } else {
    step = -(hs + 1e-9 * Eigen::MatrixXd::Identity(n, n)).ldlt().solve(gs);
  }
  Vector6d delta = Vector6d::Zero();
  for (int a = 0; a < n; ++a) delta(dofs[a]) = step(a) / scale(a);
  const Eigen::Vector3d w = delta.head<3>();
  Eigen::Isometry3d update = Eigen::Isometry3d::Identity();
  update.linear() =
      (w.norm() > 1e-12 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity());
  update.translation() = delta.tail<3>();
  return update;
}

Eigen::Isometry3d Icp(const Model& model,
                      const Cloud& scene,
                      Eigen::Isometry3d target_from_model,
                      const IcpOptions& o,
                      int* iterations,
                      IcpStop* stop) {
  const auto& mp = model.points();
  Eigen::Isometry3d model_from_target = target_from_model.inverse();
  const bool symmetric = o.point_to_plane && o.symmetric_weight > 0 && scene.viewpoint.allFinite();
  std::unique_ptr<SceneGrid> scene_grid;
  if (symmetric) scene_grid = std::make_unique<SceneGrid>(scene.points, static_cast<float>(o.symmetric_distance_m));
  const float cos_seen = static_cast<float>(std::cos(o.max_incidence_deg * M_PI / 180));
  std::vector<std::array<int, 2>> sym_pairs;  // model point, scene point
  double moved_since_pairing = 1e9;
  int it = 0;
  *stop = IcpStop::kIterationLimit;
  for (; it < o.max_iterations; ++it) {
    const Eigen::Isometry3f x = model_from_target.cast<float>();
    Matrix6d hs = Matrix6d::Zero();
    Vector6d gs = Vector6d::Zero();
    int pairs = 0;
    if (symmetric) {
      // Model points facing the sensor, each to its nearest scene point. The residual is the
      // scene point (in the model frame, moving with the update) minus the model point.
      // The pairs are found again only after the pose has moved 50 um: late iterations move
      // microns and would find the same pairs.
      if (moved_since_pairing > 5e-5) {
        moved_since_pairing = 0;
        sym_pairs = SeenModelPairs(model, scene, *scene_grid, x, cos_seen, o.symmetric_points);
      }
      SymmetricSums sums;
      for (const auto& [i, n] : sym_pairs) {
        const Eigen::Vector3d q = (x * scene.points[n]).cast<double>();
        sums.Add(q, q - mp[i].cast<double>());
      }
      pairs = sums.pairs();
      hs = sums.H();
      gs = sums.g();
    }
    CloudToModel term = CloudToModelTerm(model, scene, x, o);
    if (term.used < 6) {
      *stop = IcpStop::kTooFewCorrespondences;
      break;
    }
    Matrix6d h = term.h.selfadjointView<Eigen::Upper>();
    Vector6d g = term.g;
    if (pairs > 0) {
      // Each term counts as much as the other in total, times the weight.
      const double wgt = o.symmetric_weight * term.used / pairs;
      h += wgt * hs;
      g += wgt * gs;
    }
    const Eigen::Isometry3d update =
        o.point_to_plane ? UpdateFrom(h, g, o.planar, o.min_eigen_ratio, model.bounds().sizes().norm() / 2)
                         : Rigid(term.src, term.dst);
    model_from_target = update * model_from_target;
    // Converged when the update moves a point at the part's size less than converged_m.
    const double extent = model.bounds().sizes().norm();
    const double move = update.translation().norm() + Eigen::AngleAxisd(update.linear()).angle() * extent;
    moved_since_pairing += move;
    if (move < o.converged_m) {
      ++it;
      *stop = IcpStop::kConverged;
      break;
    }
  }
  *iterations = it;
  return model_from_target.inverse();
}

std::vector<std::array<int, 2>> Matches(const Model& model,
                                        const std::vector<Feature>& scene_features,
                                        const std::vector<int>& scene_keys,
                                        int k) {
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr mf(new pcl::PointCloud<pcl::FPFHSignature33>);
  for (const Feature& f : model.impl().features) {
    pcl::FPFHSignature33 s;
    std::copy(f.begin(), f.end(), s.histogram);
    mf->push_back(s);
  }
  pcl::KdTreeFLANN<pcl::FPFHSignature33> tree;
  tree.setInputCloud(mf);
  std::vector<std::array<int, 2>> out;
  std::vector<int> idx(k);
  std::vector<float> d(k);
  for (size_t i = 0; i < scene_features.size(); ++i) {
    pcl::FPFHSignature33 s;
    std::copy(scene_features[i].begin(), scene_features[i].end(), s.histogram);
    const int found = tree.nearestKSearch(s, k, idx, d);
    for (int j = 0; j < found; ++j) out.push_back({scene_keys[i], model.impl().keypoints[idx[j]]});
  }
  return out;
}

}  // namespace

Vector6d PointToPlaneJacobian(const Eigen::Vector3d& q, const Eigen::Vector3d& n) {
  Vector6d j;
  j << q.cross(n), n;
  return j;
}

void SymmetricSums::Add(const Eigen::Vector3d& q, const Eigen::Vector3d& e) {
  qqt_.selfadjointView<Eigen::Upper>().rankUpdate(q);
  sum_q_ += q, sum_q2_ += q.squaredNorm(), sum_qxe_ += q.cross(e), sum_e_ += e;
  ++pairs_;
}

// J = [-[q]x, I] per pair, so J'J = [|q|^2 I - q q', [q]x; -[q]x, I] and J'e = [q x e; e].
Matrix6d SymmetricSums::H() const {
  const Eigen::Matrix3d qqt = qqt_.selfadjointView<Eigen::Upper>();
  Matrix6d h;
  h.topLeftCorner<3, 3>() = sum_q2_ * Eigen::Matrix3d::Identity() - qqt;
  h.topRightCorner<3, 3>() = SkewSymmetric(sum_q_);
  h.bottomLeftCorner<3, 3>() = -SkewSymmetric(sum_q_);
  h.bottomRightCorner<3, 3>() = pairs_ * Eigen::Matrix3d::Identity();
  return h;
}

Vector6d SymmetricSums::g() const {
  Vector6d g;
  g << sum_qxe_, sum_e_;
  return g;
}

AlignReport RefineIcp(
    const Model& model, const Cloud& scene, const Pose& initial, const IcpOptions& icp, const AlignOptions& accept) {
  const double t0 = Now();
  AlignReport r;
  if (scene.points.empty()) {
    r.outcome = AlignOutcome::kNoPoints;
    r.reason = "no scene points";
    return r;
  }
  const Eigen::Isometry3d x = Icp(model, scene, ToIso(initial), icp, &r.iterations, &r.icp_stop);
  r.target_from_model = ToPose(x);
  Score(model, scene, x, icp.inlier_distance_m, &r, accept.occluder_gap_m, accept.score_margin_m);
  if (scene.viewpoint.allFinite()) {
    // The grid over the scene points near the model only: over the whole region its cells cost
    // more than the ICP (0.7 ms a tracking update); points farther cover nothing anyway.
    const float d = static_cast<float>(icp.inlier_distance_m);
    Eigen::AlignedBox3f near;
    const Eigen::AlignedBox3f b = model.bounds();
    for (int c = 0; c < 8; ++c)
      near.extend(x.cast<float>() * b.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)));
    near.min() -= Eigen::Vector3f::Constant(d), near.max() += Eigen::Vector3f::Constant(d);
    std::vector<Eigen::Vector3f> close;
    for (const auto& p : scene.points)
      if (near.contains(p)) close.push_back(p);
    r.coverage = 0;
    if (!close.empty()) {
      const SceneGrid grid(close, d);
      r.coverage =
          Coverage(model, grid, x, scene.viewpoint, static_cast<float>(std::cos(icp.max_incidence_deg * M_PI / 180)));
    }
  }
  Accept(accept, &r);
  r.seconds = Now() - t0;
  return r;
}

namespace {

// A pose hypothesis and the fraction of the scoring subset it explains.
using Hypothesis = std::pair<double, Eigen::Isometry3d>;

// 1. Hypothesise: RANSAC over triples of feature matches, pre-rejected by edge lengths and scored
// on `sub`. Keeps the best few distinct hypotheses, best first: a part with near-symmetries (a
// box with an off-centre boss) has wrong hypotheses that score almost as well before refinement.
std::vector<Hypothesis> Hypothesise(const Model& model,
                                    const Cloud& scene,
                                    const Cloud& sub,
                                    const std::vector<std::array<int, 2>>& matches,
                                    const AlignOptions& a,
                                    std::mt19937_64& rng,
                                    int* iterations) {
  std::uniform_int_distribution<size_t> pick(0, matches.size() - 1);
  const auto& mp = model.points();
  constexpr size_t kKeep = 16;
  std::vector<Hypothesis> top;
  int it = 0;
  for (; it < a.max_iterations; ++it) {
    const auto c0 = matches[pick(rng)], c1 = matches[pick(rng)], c2 = matches[pick(rng)];
    const Eigen::Vector3f s[3] = {scene.points[c0[0]], scene.points[c1[0]], scene.points[c2[0]]};
    const Eigen::Vector3f m[3] = {mp[c0[1]], mp[c1[1]], mp[c2[1]]};
    // Pre-rejection: the triangle's edges must have the same lengths in the scene and the model.
    bool ok = true;
    for (int i = 0; i < 3 && ok; ++i) {
      const int j = (i + 1) % 3;
      const float ds = (s[i] - s[j]).norm(), dm = (m[i] - m[j]).norm();
      ok = ds > 0.01f && dm > 0.01f && std::min(ds, dm) / std::max(ds, dm) >= a.edge_similarity;
    }
    if (!ok) continue;
    const Eigen::Isometry3d x = Rigid({m[0].cast<double>(), m[1].cast<double>(), m[2].cast<double>()},
                                      {s[0].cast<double>(), s[1].cast<double>(), s[2].cast<double>()});
    AlignReport r;
    Score(model, sub, x, a.inlier_distance_m, &r);
    if (top.size() < kKeep || r.inlier_fraction > top.back().first) {
      // Distinct hypotheses only: another one within 1 cm and 10 degrees replaces a worse twin.
      auto twin = std::find_if(top.begin(), top.end(), [&](const auto& h) {
        return (h.second.translation() - x.translation()).norm() < 0.01 &&
               Eigen::AngleAxisd(h.second.linear().transpose() * x.linear()).angle() < 0.17;
      });
      if (twin != top.end()) {
        if (twin->first >= r.inlier_fraction) continue;
        top.erase(twin);
      }
      top.emplace_back(r.inlier_fraction, x);
      std::sort(top.begin(), top.end(), [](const auto& p, const auto& q) { return p.first > q.first; });
      if (top.size() > kKeep) top.pop_back();
      if (top.front().first >= a.early_stop_fraction && it > 500) break;
    }
  }
  *iterations = it;
  return top;
}

// Turns of 90, 180 and 270 degrees about each of the model's principal axes through `pivot`.
std::vector<Eigen::Isometry3d> Turns(const Eigen::Matrix3d& axes, const Eigen::Vector3d& pivot) {
  std::vector<Eigen::Isometry3d> out;
  for (int k = 0; k < 3; ++k) {
    for (double angle : {M_PI / 2, M_PI, 3 * M_PI / 2}) {
      Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
      t.translate(pivot);
      t.rotate(Eigen::AngleAxisd(angle, axes.col(k)));
      t.translate(-pivot);
      out.push_back(t);
    }
  }
  return out;
}

// 2. Symmetries: parts are often boxes and plates, where a hypothesis turned by 90 or 180 degrees
// about one of the model's principal axes explains the scene almost as well. Each of the best four
// hypotheses is also tried turned that way, about the part's centroid and about the centre of
// what it explains (its inliers, in the model frame): a hypothesis that matched one symmetric
// element (a square cover on an oblong housing) is right about that element and wrong about the
// rest. The others are kept as they are.
std::vector<Eigen::Isometry3d> WithSymmetries(const Model& model,
                                              const Cloud& sub,
                                              const std::vector<Hypothesis>& top,
                                              double inlier_distance_m) {
  const auto& mp = model.points();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : mp) centroid += p.cast<double>();
  centroid /= static_cast<double>(mp.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : mp) cov += (p.cast<double>() - centroid) * (p.cast<double>() - centroid).transpose();
  const Eigen::Matrix3d axes = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors();
  std::vector<Eigen::Isometry3d> turns = {Eigen::Isometry3d::Identity()};
  for (const auto& t : Turns(axes, centroid)) turns.push_back(t);
  auto inlier_centre = [&](const Eigen::Isometry3d& x) {
    const Eigen::Isometry3f model_from_target = x.inverse().cast<float>();
    const float d2max = static_cast<float>(inlier_distance_m * inlier_distance_m);
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& p : sub.points) {
      const Eigen::Vector3f q = model_from_target * p;
      const int m = model.Nearest(q);
      if (m >= 0 && (q - mp[m]).squaredNorm() <= d2max) c += q.cast<double>(), ++n;
    }
    return n > 0 ? Eigen::Vector3d(c / n) : centroid;
  };
  std::vector<Eigen::Isometry3d> candidates;
  for (size_t i = 0; i < top.size(); ++i) {
    const Eigen::Isometry3d& x = top[i].second;
    if (i < 4) {
      for (const auto& t : turns) candidates.push_back(x * t);
      for (const auto& t : Turns(axes, inlier_centre(x))) candidates.push_back(x * t);
    } else {
      candidates.push_back(x);
    }
  }
  return candidates;
}

// The rank of a fit: the fraction of the scene it explains times the fraction of the part's
// visible surface the scene covers. A twin (the cover matched, the housing turned) explains most
// of the scene but leaves part of the model uncovered. Without a viewpoint: a tight inlier
// distance (it tells near-twins apart, less well).
class Ranker {
 public:
  Ranker(const Model& model, const Cloud& scene, const AlignOptions& a, const IcpOptions& refine)
      : model_(model),
        viewpoint_(scene.viewpoint),
        a_(a),
        grid_(scene.points, static_cast<float>(a.inlier_distance_m)),
        cos_seen_(static_cast<float>(std::cos(refine.max_incidence_deg * M_PI / 180))) {}
  double operator()(const Cloud& sc, const Pose& pose) const {
    AlignReport r;
    if (!viewpoint_.allFinite()) {
      Score(model_, sc, ToIso(pose), 0.4 * a_.inlier_distance_m, &r);
      return r.inlier_fraction;
    }
    Score(model_, sc, ToIso(pose), a_.inlier_distance_m, &r);
    return r.inlier_fraction * Coverage(model_, grid_, ToIso(pose), viewpoint_, cos_seen_);
  }

 private:
  const Model& model_;
  Eigen::Vector3f viewpoint_;
  const AlignOptions& a_;
  SceneGrid grid_;
  float cos_seen_;
};

// 3. Rank: each candidate refined on a subset of the scene (coarse, cheap) and ranked, best first.
std::vector<std::pair<double, Pose>> RankCandidates(const Model& model,
                                                    const Cloud& scene,
                                                    const std::vector<Eigen::Isometry3d>& candidates,
                                                    const Ranker& rank,
                                                    const AlignOptions& a,
                                                    const IcpOptions& refine,
                                                    const std::function<bool(const Pose&)>& admissible,
                                                    std::mt19937_64& rng) {
  Cloud coarse_scene;
  coarse_scene.viewpoint = scene.viewpoint;
  coarse_scene.points = scene.points;
  std::shuffle(coarse_scene.points.begin(), coarse_scene.points.end(), rng);
  coarse_scene.points.resize(std::min<size_t>(coarse_scene.points.size(), 800));
  IcpOptions coarse = refine;   // the symmetric term only in the polish: from a rough start it
  coarse.symmetric_weight = 0;  //   pulls the model's boundary onto the wrong scene points
  std::vector<std::pair<double, Pose>> ranked;
  for (const Eigen::Isometry3d& x : candidates) {
    const AlignReport refined = RefineIcp(model, coarse_scene, ToPose(x), coarse, a);
    if (admissible && !admissible(refined.target_from_model)) continue;
    ranked.emplace_back(rank(coarse_scene, refined.target_from_model), refined.target_from_model);
  }
  std::sort(ranked.begin(), ranked.end(), [](const auto& p, const auto& q) { return p.first > q.first; });
  return ranked;
}

// 4. Polish: the best six distinct candidates settled on the whole scene and ranked again (a
// turned hypothesis needs more iterations to slide home); the winner polished to convergence,
// with the symmetric term.
AlignReport Polish(const Model& model,
                   const Cloud& scene,
                   const std::vector<std::pair<double, Pose>>& ranked,
                   const Ranker& rank,
                   const AlignOptions& a,
                   const IcpOptions& refine,
                   const std::function<bool(const Pose&)>& admissible) {
  IcpOptions polish = refine;
  polish.max_distance_m = 2 * a.inlier_distance_m;
  polish.max_iterations = 300;  // sliding along flat faces converges slowly; each iteration costs ~50 us
  polish.converged_m = 1e-6;
  IcpOptions settle = polish;  // for ranking the best few: without the (costlier) symmetric term
  settle.symmetric_weight = 0;
  settle.max_iterations = 100;
  AlignReport chosen;
  chosen.outcome = AlignOutcome::kInadmissible;
  chosen.reason = "no admissible pose (every fit breaks the support rule)";
  double chosen_score = -1;
  std::vector<Pose> polished;
  for (const auto& entry : ranked) {
    const Pose& pose = entry.second;
    if (polished.size() >= 6) break;
    // Distinct ones only.
    if (std::any_of(polished.begin(), polished.end(), [&](const Pose& q) {
          return (q.translation() - pose.translation()).norm() < 0.005 &&
                 Eigen::AngleAxisd(q.RotationMatrix().transpose() * pose.RotationMatrix()).angle() < 0.05;
        })) {
      continue;
    }
    polished.push_back(pose);
    AlignReport r = RefineIcp(model, scene, pose, settle, a);
    if (admissible && !admissible(r.target_from_model)) continue;
    const double score = rank(scene, r.target_from_model);
    if (score > chosen_score) {
      chosen_score = score;
      chosen = r;
    }
  }
  if (chosen_score >= 0) {
    chosen = RefineIcp(model, scene, chosen.target_from_model, polish, a);
    if (admissible && !admissible(chosen.target_from_model)) {
      chosen.success = false;
      chosen.outcome = AlignOutcome::kInadmissible;
      chosen.reason = "no admissible pose (the polished fit breaks the support rule)";
    }
  }
  return chosen;
}

}  // namespace

// Global alignment in four steps: hypothesise (RANSAC on FPFH matches), symmetries (the best
// hypotheses turned), rank (coarse ICP, explained x covered), polish (settle the best few, polish
// the winner).
AlignReport AlignGlobal(const Model& model,
                        const Cloud& scene,
                        const AlignOptions& a,
                        const IcpOptions& refine,
                        const std::function<bool(const Pose&)>& admissible) {
  const double t0 = Now();
  AlignReport best;
  if (scene.points.size() < 30 || scene.normals.size() != scene.points.size()) {
    best.outcome = AlignOutcome::kNoPoints;
    best.reason = scene.points.empty() ? "no scene points in the region" : "too few scene points (or no normals)";
    return best;
  }
  const std::vector<int> keys = Keypoints(scene.points, model.impl().keypoint_voxel, model.impl().iss);
  if (keys.empty()) {
    best.outcome = AlignOutcome::kNoMatches;
    best.reason = "no keypoints in the scene";
    return best;
  }
  const std::vector<Feature> features = ComputeFpfh(scene.points, scene.normals, keys, model.impl().feature_radius);
  const auto matches = Matches(model, features, keys, a.correspondences_per_point);
  if (matches.size() < 3) {
    best.outcome = AlignOutcome::kNoMatches;
    best.reason = "no feature matches";
    return best;
  }
  // Scoring subset of the scene. One random sequence runs through every step, so a search is
  // reproducible for a seed.
  std::mt19937_64 rng(a.seed);
  std::vector<Eigen::Vector3f> subset = scene.points;
  std::shuffle(subset.begin(), subset.end(), rng);
  subset.resize(std::min<size_t>(subset.size(), static_cast<size_t>(a.score_points)));
  Cloud sub;
  sub.points = subset;
  int iterations = 0;
  const std::vector<Hypothesis> top = Hypothesise(model, scene, sub, matches, a, rng, &iterations);
  if (top.empty()) {
    best.outcome = AlignOutcome::kNoMatches;
    best.reason = "no consistent feature triple";
    best.seconds = Now() - t0;
    return best;
  }
  const std::vector<Eigen::Isometry3d> candidates = WithSymmetries(model, sub, top, a.inlier_distance_m);
  const Ranker rank(model, scene, a, refine);
  const auto ranked = RankCandidates(model, scene, candidates, rank, a, refine, admissible, rng);
  AlignReport chosen = Polish(model, scene, ranked, rank, a, refine, admissible);
  chosen.iterations = iterations;
  chosen.seconds = Now() - t0;
  return chosen;
}

}  // namespace sar::registration
