#include <pcl/features/normal_3d_omp.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "internal.h"
#include "sar/core/error.h"

namespace sar::tracking {

void PreprocessOptions::Check() const {
  SAR_CHECK_MSG(!region.isEmpty() && target_points >= 50, "preprocess region / target_points " << target_points);
  SAR_CHECK_MSG(normal_radius_m > 0, "normal_radius_m");
}
void AlignOptions::Check() const {
  SAR_CHECK_MSG(max_iterations > 0 && correspondences_per_point >= 1 && score_points >= 10, "align counts");
  SAR_CHECK_MSG(edge_similarity > 0 && edge_similarity < 1 && inlier_distance_m > 0 && max_rmse_m > 0, "align thresholds");
  SAR_CHECK_MSG(min_inlier_fraction > 0 && min_inlier_fraction <= 1, "min_inlier_fraction");
}
void IcpOptions::Check() const {
  SAR_CHECK_MSG(max_distance_m > 0 && max_iterations > 0 && converged_m > 0 && inlier_distance_m > 0, "icp options");
}

Eigen::Isometry3d Rigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  Eigen::Matrix3Xd a(3, src.size()), b(3, dst.size());
  for (size_t i = 0; i < src.size(); ++i) a.col(static_cast<Eigen::Index>(i)) = src[i], b.col(static_cast<Eigen::Index>(i)) = dst[i];
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.matrix() = Eigen::umeyama(a, b, false);
  return t;
}

Preprocessor::Preprocessor(const PinholeCamera& k, const Pose& workbench_from_depth, PreprocessOptions options)
    : k_(k), workbench_from_depth_(workbench_from_depth), options_(options) {
  options_.Check();
  rays_.resize(static_cast<size_t>(k_.width) * k_.height, Eigen::Vector3f::Zero());
  for (int y = 0; y < k_.height; ++y) {
    for (int x = 0; x < k_.width; ++x) {
      if (auto r = k_.Undistort(k_.NormalizedFromPixel({x, y}))) {
        rays_[static_cast<size_t>(y) * k_.width + x] = Eigen::Vector3f(static_cast<float>(r->x()), static_cast<float>(r->y()), 1.0f);
      }
    }
  }
}

SceneCloud Preprocessor::Run(const DepthFrame& f) const {
  SceneCloud s;
  s.timestamp_s = f.timestamp_s;
  if (f.width != k_.width || f.height != k_.height || f.depth_mm.size() != rays_.size()) return s;  // a frame of another sensor
  const Eigen::Matrix3f r = workbench_from_depth_.RotationMatrix().cast<float>();
  const Eigen::Vector3f t = workbench_from_depth_.translation().cast<float>();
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
    const Eigen::Vector3f p = r * (rays_[i] * (mm * 0.001f)) + t;
    if (p.allFinite() && region.contains(p)) in.push_back(p);
  }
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

void EstimateNormals(SceneCloud* cloud, double radius, const Eigen::Vector3f& viewpoint) {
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

namespace {

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Inlier fraction and RMSE of the scene under workbench_from_part.
void Score(const PartModel& model, const SceneCloud& scene, const Eigen::Isometry3d& workbench_from_part,
           double inlier_distance, AlignReport* r) {
  const Eigen::Isometry3f part_from_wb = workbench_from_part.inverse().cast<float>();
  const float d2max = static_cast<float>(inlier_distance * inlier_distance);
  int inliers = 0;
  double sum = 0;
  for (const auto& s : scene.points) {
    const Eigen::Vector3f q = part_from_wb * s;
    const int n = model.Nearest(q);
    if (n < 0) continue;
    const float d2 = (q - model.points()[n]).squaredNorm();
    if (d2 <= d2max) ++inliers, sum += d2;
  }
  r->inlier_fraction = scene.points.empty() ? 0 : static_cast<double>(inliers) / scene.points.size();
  r->rmse_m = inliers ? std::sqrt(sum / inliers) : 0;
}

void Accept(const AlignOptions& a, AlignReport* r) {
  r->success = r->inlier_fraction >= a.min_inlier_fraction && r->rmse_m <= a.max_rmse_m;
  if (!r->success) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s: %.0f %% of the scene points fit the model (need %.0f %%), RMSE %.1f mm (max %.1f)",
                  r->inlier_fraction < a.min_inlier_fraction ? "too few inliers" : "RMSE too high", 100 * r->inlier_fraction,
                  100 * a.min_inlier_fraction, 1000 * r->rmse_m, 1000 * a.max_rmse_m);
    r->reason = buf;
  }
}

Eigen::Isometry3d Icp(const PartModel& model, const SceneCloud& scene, Eigen::Isometry3d workbench_from_part,
                      const IcpOptions& o, int* iterations) {
  const auto& mp = model.points();
  const auto& mn = model.normals();
  const float dmax2 = static_cast<float>(o.max_distance_m * o.max_distance_m);
  Eigen::Isometry3d part_from_wb = workbench_from_part.inverse();
  int it = 0;
  for (; it < o.max_iterations; ++it) {
    const Eigen::Isometry3f x = part_from_wb.cast<float>();
    Eigen::Matrix<double, 6, 6> h = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    std::vector<Eigen::Vector3d> src, dst;
    int used = 0;
    for (const auto& s : scene.points) {
      const Eigen::Vector3f q = x * s;
      const int n = model.Nearest(q);
      if (n < 0) continue;
      const Eigen::Vector3f d = q - mp[n];
      if (d.squaredNorm() > dmax2) continue;
      ++used;
      if (o.point_to_plane) {
        const Eigen::Vector3d qd = q.cast<double>(), nd = mn[n].cast<double>();
        Eigen::Matrix<double, 6, 1> j;
        j << qd.cross(nd), nd;
        const double r = nd.dot(d.cast<double>());
        // Geman-McClure weights: readings far off the surface (a neighbour's depth at an edge)
        // pull less than those on it.
        const double sr = r / o.robust_scale_m;
        const double wgt = o.robust_scale_m > 0 ? 1.0 / ((1 + sr * sr) * (1 + sr * sr)) : 1.0;
        h += wgt * j * j.transpose();
        g += wgt * j * r;
      } else {
        src.push_back(q.cast<double>());
        dst.push_back(mp[n].cast<double>());
      }
    }
    if (used < 6) break;
    Eigen::Isometry3d update = Eigen::Isometry3d::Identity();
    if (o.point_to_plane) {
      const Eigen::Matrix<double, 6, 1> delta = -(h + 1e-9 * Eigen::Matrix<double, 6, 6>::Identity()).ldlt().solve(g);
      const Eigen::Vector3d w = delta.head<3>();
      update.linear() = (w.norm() > 1e-12 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix()
                                           : Eigen::Matrix3d::Identity());
      update.translation() = delta.tail<3>();
    } else {
      update = Rigid(src, dst);
    }
    part_from_wb = update * part_from_wb;
    // Converged when the update moves a point at the part's size less than converged_m.
    const double extent = model.bounds().sizes().norm();
    const double move = update.translation().norm() + Eigen::AngleAxisd(update.linear()).angle() * extent;
    if (move < o.converged_m) {
      ++it;
      break;
    }
  }
  *iterations = it;
  return part_from_wb.inverse();
}

std::vector<std::array<int, 2>> Matches(const PartModel& model, const std::vector<Feature>& scene_features,
                                        const std::vector<int>& scene_keys, int k) {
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

AlignReport RefineIcp(const PartModel& model, const SceneCloud& scene, const Pose& initial, const IcpOptions& icp,
                      const AlignOptions& accept) {
  const double t0 = Now();
  AlignReport r;
  if (scene.points.empty()) {
    r.reason = "no scene points";
    return r;
  }
  const Eigen::Isometry3d x = Icp(model, scene, ToIso(initial), icp, &r.iterations);
  r.workbench_from_part = ToPose(x);
  Score(model, scene, x, icp.inlier_distance_m, &r);
  Accept(accept, &r);
  r.seconds = Now() - t0;
  return r;
}

AlignReport AlignGlobal(const PartModel& model, const SceneCloud& scene, const AlignOptions& a, const IcpOptions& refine) {
  const double t0 = Now();
  AlignReport best;
  if (scene.points.size() < 30 || scene.normals.size() != scene.points.size()) {
    best.reason = scene.points.empty() ? "no scene points in the region" : "too few scene points (or no normals)";
    return best;
  }
  const std::vector<int> keys = VoxelSubsample(scene.points, model.impl().keypoint_voxel);
  const std::vector<Feature> features = ComputeFpfh(scene.points, scene.normals, keys, model.impl().feature_radius);
  const auto matches = Matches(model, features, keys, a.correspondences_per_point);
  if (matches.size() < 3) {
    best.reason = "no feature matches";
    return best;
  }
  // Scoring subset of the scene.
  std::mt19937_64 rng(a.seed);
  std::vector<Eigen::Vector3f> subset = scene.points;
  std::shuffle(subset.begin(), subset.end(), rng);
  subset.resize(std::min<size_t>(subset.size(), static_cast<size_t>(a.score_points)));
  SceneCloud sub;
  sub.points = subset;
  std::uniform_int_distribution<size_t> pick(0, matches.size() - 1);
  const auto& mp = model.points();
  // The best few hypotheses, each refined: a part with near-symmetries (a box with an
  // off-centre boss) has wrong hypotheses that score almost as well before refinement.
  constexpr size_t kKeep = 16;
  std::vector<std::pair<double, Eigen::Isometry3d>> top;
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
  if (top.empty()) {
    best.reason = "no consistent feature triple";
    best.seconds = Now() - t0;
    return best;
  }
  // Near-symmetries: parts are often boxes and plates, where a hypothesis turned by 90 or 180
  // degrees about one of the part's principal axes explains the scene almost as well. Each of the
  // best hypotheses is also tried turned that way; the finest fit decides.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : mp) centroid += p.cast<double>();
  centroid /= static_cast<double>(mp.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : mp) cov += (p.cast<double>() - centroid) * (p.cast<double>() - centroid).transpose();
  const Eigen::Matrix3d axes = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors();
  std::vector<Eigen::Isometry3d> turns = {Eigen::Isometry3d::Identity()};
  for (int k = 0; k < 3; ++k) {
    for (double angle : {M_PI / 2, M_PI, 3 * M_PI / 2}) {
      Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
      t.translate(centroid);
      t.rotate(Eigen::AngleAxisd(angle, axes.col(k)));
      t.translate(-centroid);
      turns.push_back(t);
    }
  }
  std::vector<Eigen::Isometry3d> candidates;
  for (size_t i = 0; i < top.size(); ++i) {
    if (i < 4) {
      for (const auto& t : turns) candidates.push_back(top[i].second * t);
    } else {
      candidates.push_back(top[i].second);
    }
  }
  AlignReport chosen;
  double chosen_score = -1;
  for (const Eigen::Isometry3d& x : candidates) {
    AlignReport refined = RefineIcp(model, scene, ToPose(x), refine, a);
    // Judged with a tighter inlier distance than the acceptance: it tells near-twins apart.
    AlignReport tight;
    Score(model, scene, ToIso(refined.workbench_from_part), 0.4 * a.inlier_distance_m, &tight);
    if (tight.inlier_fraction > chosen_score) {
      chosen_score = tight.inlier_fraction;
      chosen = refined;
    }
  }
  // Polish: a tight ICP to convergence from the chosen hypothesis.
  IcpOptions polish = refine;
  polish.max_distance_m = 2 * a.inlier_distance_m;
  polish.max_iterations = 300;  // sliding along flat faces converges slowly; each iteration costs ~50 us
  polish.converged_m = 1e-6;
  chosen = RefineIcp(model, scene, chosen.workbench_from_part, polish, a);
  chosen.iterations = it;
  chosen.seconds = Now() - t0;
  return chosen;
}

}  // namespace sar::tracking
