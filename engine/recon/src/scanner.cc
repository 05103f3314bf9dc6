#include "sar/recon/scanner.h"

#include <pcl/ModelCoefficients.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>
#include <pcl/surface/poisson.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <unordered_map>

#include "sar/core/error.h"
#include "sar/core/options.h"
#include "sar/tracking/tracking.h"

namespace sar::recon {

const OptionTable<ScanOptions>& ScanOptions::Table() {
  using O = ScanOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Section("fusion", &O::fusion, FusionOptions::Table())
                                          .Add("plane_distance_m", &O::plane_distance_m, Range::Above(0))
                                          .Add("cluster_tolerance_m", &O::cluster_tolerance_m, Range::Above(0))
                                          .Add("min_cluster_points", &O::min_cluster_points, Range::AtLeast(11))
                                          .Add("background_tolerance_m", &O::background_tolerance_m, Range::Above(0))
                                          .Add("registration_points", &O::registration_points, Range::AtLeast(200))
                                          .Add("min_inlier_fraction", &O::min_inlier_fraction, Range::AboveUpTo(0, 1))
                                          .Add("max_rmse_m", &O::max_rmse_m, Range::Above(0))
                                          .Add("max_step_deg", &O::max_step_deg, Range::Above(0))
                                          .Add("max_step_m", &O::max_step_m, Range::Above(0))
                                          .Add("max_lost_frames", &O::max_lost_frames, Range::AtLeast(1))
                                          .Add("min_frames", &O::min_frames, Range::AtLeast(2))
                                          .Add("keyframe_deg", &O::keyframe_deg, Range::Above(0))
                                          .Add("keyframe_m", &O::keyframe_m, Range::Above(0))
                                          .Add("model_voxel_m", &O::model_voxel_m, Range::Above(0))
                                          .Add("loop_max_deg", &O::loop_max_deg, Range::Above(0))
                                          .Add("min_coverage_deg", &O::min_coverage_deg, Range::Between(0, 360))
                                          .Add("poisson_depth", &O::poisson_depth, Range::Between(5, 12))
                                          .Add("fill_base", &O::fill_base);
  return table;
}
bool ScanOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void ScanOptions::Check() const { Table().Check(*this); }

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Eigen::Vector3f Transform(const Pose& p, const Eigen::Vector3f& x) { return (p * x.cast<double>()).cast<float>(); }
Eigen::Vector3f Rotate(const Pose& p, const Eigen::Vector3f& x) {
  return (p.rotation() * x.cast<double>()).cast<float>();
}

// The readings of one frame, every second pixel, in the sensor frame.
struct Readings {
  std::vector<Eigen::Vector3f> points;
  std::vector<int> pixel;           ///< index into the frame
  std::vector<uint8_t> background;  ///< 1: matches the empty scene
};

// Surface points with normals (sensor frame) of a keyframe, for the pose graph.
struct KeyCloud {
  std::vector<Eigen::Vector3f> points, normals;
};

// Frame to model: the surface a frame sees for the first time has no partner in the model, so
// pairs are kept only within `reach` (a coarse pass from the prediction, then a fine one).
tracking::IcpOptions ScanIcp(double reach = 0.005) {
  tracking::IcpOptions o;
  o.max_distance_m = reach;
  o.max_iterations = 60;
  o.converged_m = 1e-5;
  o.symmetric_points = 1000;
  return o;
}

tracking::ModelOptions ScanModelOptions(const ScanOptions& s) {
  tracking::ModelOptions m;
  m.grid_voxel_m = s.model_voxel_m;
  m.grid_margin_m = 0.025;
  return m;
}

std::vector<int> Subsample(const std::vector<Eigen::Vector3f>& points, int target) {
  // Voxel size grown until about `target` remain.
  if (static_cast<int>(points.size()) <= target) {
    std::vector<int> all(points.size());
    std::iota(all.begin(), all.end(), 0);
    return all;
  }
  double voxel = 0.002;
  std::vector<int> keep;
  for (int k = 0; k < 12; ++k, voxel *= 1.25) {
    keep = tracking::VoxelSubsampleIndices(points, voxel);
    if (static_cast<int>(keep.size()) <= target * 1.2) break;
  }
  return keep;
}

// Pose displacement over a cloud: mean |a p - b p|.
double MeanDisplacement(const Pose& a, const Pose& b, const std::vector<Eigen::Vector3f>& pts) {
  if (pts.empty()) return 0;
  double s = 0;
  size_t n = 0;
  for (size_t i = 0; i < pts.size(); i += 7, ++n)
    s += ((a * pts[i].cast<double>()) - (b * pts[i].cast<double>())).norm();
  return s / static_cast<double>(n);
}

}  // namespace

struct Scanner::Impl {
  PinholeCamera k;
  ScanOptions o;
  std::vector<Eigen::Vector3f> rays;  ///< z = 1 rays per pixel (0 where the lens has none)
  std::vector<uint16_t> background;   ///< the empty scene's nearest reading per pixel (0: none)
  std::optional<ColorCamera> color_camera;
  std::vector<ScanFrame> frames;
  std::vector<std::vector<uint16_t>> part_depth;             ///< per frame: the part's readings (0 elsewhere)
  std::vector<Image> colors;                                 ///< per frame (empty when none)
  std::map<size_t, KeyCloud> key_clouds;                     ///< frame -> its registration cloud, for keyframes
  std::vector<Eigen::Vector3f> model_points, model_normals;  ///< object frame
  struct Cell {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero(), normal = Eigen::Vector3f::Zero();
    int n = 0;
  };
  std::unordered_map<int64_t, Cell> cells;  ///< every registered frame's points, averaged per voxel
  std::shared_ptr<const tracking::PartModel> model, model_with_features;
  size_t last_key = 0;
  int lost_run = 0;
  bool lost = false;
  std::string lost_reason;
  double register_s = 0;

  Readings Read(const DepthFrame& f) const;
  void Accumulate(const KeyCloud& cloud, const Pose& object_from_depth);
  void RebuildModel();
};

Scanner::Scanner(const PinholeCamera& k, ScanOptions o) : impl_(std::make_unique<Impl>()) {
  o.Check();
  impl_->k = k;
  impl_->o = o;
  impl_->rays = k.PixelRays();
}

Scanner::~Scanner() = default;
bool Scanner::lost() const { return impl_->lost; }
const std::vector<ScanFrame>& Scanner::frames() const { return impl_->frames; }
void Scanner::SetColorCamera(const ColorCamera& c) { impl_->color_camera = c; }

void Scanner::AddBackground(const DepthFrame& f) {
  Impl& m = *impl_;
  SAR_CHECK_MSG(m.frames.empty(), "the empty scene is scanned before the part");
  if (f.depth_mm.size() != m.rays.size())
    throw InputError({"", 0, 0, "empty-scene frame"}, "an empty-scene frame of another size than the sensor's");
  if (m.background.empty()) m.background.assign(m.rays.size(), 0);
  for (size_t i = 0; i < m.rays.size(); ++i) {
    const uint16_t d = f.depth_mm[i];
    if (d != 0 && (m.background[i] == 0 || d < m.background[i])) m.background[i] = d;
  }
}

Readings Scanner::Impl::Read(const DepthFrame& f) const {
  Readings r;
  const float max_mm = static_cast<float>(o.fusion.max_depth_m * 1000);
  const float tol_mm = static_cast<float>(o.background_tolerance_m * 1000);
  for (int y = 0; y < f.height; y += 2) {
    for (int x = 0; x < f.width; x += 2) {
      const size_t i = static_cast<size_t>(y) * f.width + x;
      const uint16_t mm = f.depth_mm[i];
      if (mm == 0 || mm > max_mm || rays[i].z() == 0) continue;
      r.points.push_back(rays[i] * (mm * 0.001f));
      r.pixel.push_back(static_cast<int>(i));
      r.background.push_back(!background.empty() && background[i] != 0 && mm > background[i] - tol_mm);
    }
  }
  return r;
}

void Scanner::Impl::Accumulate(const KeyCloud& c, const Pose& object_from_depth) {
  const float inv = static_cast<float>(1.0 / o.model_voxel_m);
  for (size_t i = 0; i < c.points.size(); ++i) {
    const Eigen::Vector3f p = Transform(object_from_depth, c.points[i]);
    const Eigen::Vector3f g = p * inv;
    const int64_t key = ((static_cast<int64_t>(std::floor(g.x())) + (1 << 20)) << 42) |
                        ((static_cast<int64_t>(std::floor(g.y())) + (1 << 20)) << 21) |
                        (static_cast<int64_t>(std::floor(g.z())) + (1 << 20));
    Cell& cell = cells[key];
    cell.sum += p;
    cell.normal += Rotate(object_from_depth, c.normals[i]);
    ++cell.n;
  }
}

void Scanner::Impl::RebuildModel() {
  // The mean of each voxel's readings: the model is less noisy than any one frame.
  model_points.clear(), model_normals.clear();
  for (const auto& [key, cell] : cells) {
    if (cell.normal.norm() < 1e-6f) continue;
    model_points.push_back(cell.sum / static_cast<float>(cell.n));
    model_normals.push_back(cell.normal.normalized());
  }
  model = tracking::PartModel::FromPoints(model_points, model_normals, ScanModelOptions(o), false);
  model_with_features.reset();
}

const ScanFrame& Scanner::Add(const DepthFrame& f, const ColorFrame* color) {
  Impl& m = *impl_;
  const auto t0 = std::chrono::steady_clock::now();
  if (f.width != m.k.width || f.height != m.k.height || f.depth_mm.size() != m.rays.size()) {
    throw InputError({"", 0, 0, "depth frame"},
                     "depth frame " + std::to_string(f.index) + " is " + std::to_string(f.width) + "x" +
                         std::to_string(f.height) + ", the sensor's are " + std::to_string(m.k.width) + "x" +
                         std::to_string(m.k.height));
  }
  SAR_CHECK_MSG(!m.lost, "tracking was lost: the scan has stopped");
  ScanFrame sf;
  sf.index = f.index;
  const bool first = m.frames.empty();
  // The prediction: the last pose moved on by the last step (a turntable turns evenly, a hand
  // moves smoothly).
  Pose predicted;
  if (!first) {
    const ScanFrame* last = nullptr;
    const ScanFrame* before = nullptr;
    for (auto it = m.frames.rbegin(); it != m.frames.rend(); ++it) {
      if (!it->registered) continue;
      if (!last) {
        last = &*it;
      } else {
        before = &*it;
        break;
      }
    }
    predicted = last->object_from_depth;
    if (before && last->index - before->index == 1 && m.lost_run == 0) {
      predicted = last->object_from_depth * (before->object_from_depth.Inverse() * last->object_from_depth);
    }
  }

  // 1. The bench plane (RANSAC), oriented towards the sensor.
  const Readings r = m.Read(f);
  auto fail = [&](const std::string& why) -> const ScanFrame& {
    if (first) {
      throw InputError({"", 0, 0, "first frame"},
                       "no part in view in the first frame (" + std::to_string(f.index) + "): " + why);
    }
    sf.reason = why;
    m.frames.push_back(sf);
    m.part_depth.emplace_back();
    m.colors.emplace_back();
    if (++m.lost_run >= m.o.max_lost_frames) {
      m.lost = true;
      m.lost_reason = "tracking lost at frame " + std::to_string(f.index) + " (" + std::to_string(m.lost_run) +
                      " frames in a row did not register; the last: " + why + ")";
    }
    m.register_s += Seconds(t0);
    return m.frames.back();
  };
  if (r.points.size() < 500) return fail("almost no depth readings (" + std::to_string(r.points.size()) + ")");
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : r.points) cloud->push_back({p.x(), p.y(), p.z()});
  Eigen::Vector3f n;
  float d = 0;
  {
    pcl::SACSegmentation<pcl::PointXYZ> sac;
    sac.setOptimizeCoefficients(true);
    sac.setMethodType(pcl::SAC_RANSAC);
    sac.setDistanceThreshold(m.o.plane_distance_m * 0.5);
    sac.setMaxIterations(200);
    if (first) {
      sac.setModelType(pcl::SACMODEL_PLANE);
    } else {
      // Where the bench should be: the object frame's z = 0 plane seen from the predicted pose.
      const Eigen::Vector3f up = Rotate(predicted.Inverse(), Eigen::Vector3f::UnitZ());
      sac.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
      sac.setAxis(up);
      sac.setEpsAngle(20.0 * M_PI / 180);
    }
    sac.setInputCloud(cloud);
    pcl::PointIndices inliers;
    pcl::ModelCoefficients coef;
    sac.segment(inliers, coef);
    if (inliers.indices.size() < 300 || coef.values.size() != 4) return fail("the bench plane was not found");
    n = Eigen::Vector3f(coef.values[0], coef.values[1], coef.values[2]);
    d = coef.values[3];
    const float len = n.norm();
    n /= len, d /= len;
    if (d < 0) n = -n, d = -d;  // the sensor (origin) on the positive side
  }
  // 2. Above the bench, inside the scan region (around the part's predicted place).
  const Eigen::AlignedBox3f region = m.o.fusion.region.cast<float>();
  const float top = region.max().z();
  std::vector<int> above;
  for (size_t i = 0; i < r.points.size(); ++i) {
    const float h = n.dot(r.points[i]) + d;
    if (h < m.o.plane_distance_m || h > top || r.background[i]) continue;
    if (!first) {
      const Eigen::Vector3f q = Transform(predicted, r.points[i]);
      if (q.x() < region.min().x() || q.y() < region.min().y() || q.x() > region.max().x() || q.y() > region.max().y())
        continue;
    }
    above.push_back(static_cast<int>(i));
  }
  if (static_cast<int>(above.size()) < m.o.min_cluster_points) {
    return fail("nothing stands on the bench inside the scan region (" + std::to_string(above.size()) + " readings)");
  }
  // 3. The part's cluster: the largest (Euclidean clustering).
  pcl::PointCloud<pcl::PointXYZ>::Ptr part(new pcl::PointCloud<pcl::PointXYZ>);
  for (int i : above) part->push_back(cloud->points[i]);
  std::vector<pcl::PointIndices> clusters;
  {
    pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
    ec.setClusterTolerance(m.o.cluster_tolerance_m);
    ec.setMinClusterSize(m.o.min_cluster_points);
    ec.setMaxClusterSize(static_cast<int>(part->size()));
    ec.setSearchMethod(tree);
    ec.setInputCloud(part);
    ec.extract(clusters);
  }
  if (clusters.empty())
    return fail("no cluster of at least " + std::to_string(m.o.min_cluster_points) + " readings above the bench");
  const pcl::PointIndices& best = *std::max_element(clusters.begin(), clusters.end(), [](const auto& a, const auto& b) {
    return a.indices.size() < b.indices.size();
  });
  std::vector<Eigen::Vector3f> pts;
  std::vector<uint8_t> mask(m.rays.size(), 0);
  for (int j : best.indices) {
    const int i = above[j];
    pts.push_back(r.points[i]);
    const int px = r.pixel[i];
    // The 2 x 2 block this reading stands for.
    mask[px] = 1;
    if ((px % f.width) + 1 < f.width) mask[px + 1] = 1;
    if (px + f.width < static_cast<int>(mask.size())) mask[px + f.width] = 1;
    if ((px % f.width) + 1 < f.width && px + f.width + 1 < static_cast<int>(mask.size())) mask[px + f.width + 1] = 1;
  }
  std::vector<uint16_t> depth(m.rays.size(), 0);
  int kept = 0;
  for (size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i] || f.depth_mm[i] == 0 || m.rays[i].z() == 0) continue;
    const float h = n.dot(m.rays[i] * (f.depth_mm[i] * 0.001f)) + d;
    if (h < m.o.plane_distance_m) continue;
    depth[i] = f.depth_mm[i];
    ++kept;
  }
  sf.part_points = kept;

  // 4. The registration cloud: downsampled, with normals towards the sensor.
  tracking::SceneCloud scene;
  scene.viewpoint = Eigen::Vector3f::Zero();
  for (int i : Subsample(pts, m.o.registration_points)) scene.points.push_back(pts[i]);
  scene.valid_in_region = static_cast<int>(scene.points.size());
  tracking::EstimateNormals(&scene, 0.008, Eigen::Vector3f::Zero());
  KeyCloud kc{scene.points, scene.normals};

  if (first) {
    // The object frame: z up from the bench, origin on the bench below the part's centre, x along
    // the sensor's x.
    Eigen::Vector3f c = Eigen::Vector3f::Zero();
    for (const auto& p : pts) c += p;
    c /= static_cast<float>(pts.size());
    const Eigen::Vector3f origin = c - (n.dot(c) + d) * n;
    Eigen::Vector3f x = Eigen::Vector3f::UnitX() - n.x() * n;
    x.normalize();
    Eigen::Matrix3d rot;
    rot.col(0) = x.cast<double>(), rot.col(1) = n.cross(x).cast<double>(), rot.col(2) = n.cast<double>();
    const Pose depth_from_object(rot, origin.cast<double>());
    sf.object_from_depth = depth_from_object.Inverse();
    sf.registered = true;
    sf.keyframe = true;
    sf.method = "first";
    sf.inlier_fraction = 1;
  } else {
    tracking::AlignOptions accept;
    accept.min_inlier_fraction = m.o.min_inlier_fraction;
    accept.max_rmse_m = m.o.max_rmse_m;
    const tracking::IcpOptions icp = ScanIcp();
    auto plausible = [&](const Pose& object_from_depth) {
      const Pose step = predicted.Inverse() * object_from_depth;
      return step.AngleRad() * 180 / M_PI <= m.o.max_step_deg && step.translation().norm() <= m.o.max_step_m;
    };
    tracking::AlignReport rep = tracking::RefineIcp(*m.model, scene, predicted.Inverse(), ScanIcp(0.015), accept);
    rep = tracking::RefineIcp(*m.model, scene, rep.workbench_from_part, icp, accept);
    sf.method = "icp";
    if (!rep.success || !plausible(rep.workbench_from_part.Inverse())) {
      // Large motion (or a wrong fit): the feature-based search against the model so far.
      if (!m.model_with_features) {
        m.model_with_features =
            tracking::PartModel::FromPoints(m.model_points, m.model_normals, ScanModelOptions(m.o), true);
      }
      tracking::AlignOptions global = accept;
      const tracking::AlignReport g = tracking::AlignGlobal(*m.model_with_features, scene, global, icp);
      // A global search needs no prediction: its fit to the model is its test.
      if (g.success) {
        rep = g;
        sf.method = "fpfh";
      } else if (rep.success) {
        rep.success = false;
        rep.reason = "ICP moved the sensor implausibly far, and the feature search found no fit (" + g.reason + ")";
      } else {
        rep.reason = "ICP: " + rep.reason + "; feature search: " + g.reason;
      }
    }
    sf.inlier_fraction = rep.inlier_fraction;
    sf.rmse_m = rep.rmse_m;
    if (!rep.success) {
      return fail("did not register: " + rep.reason);
    }
    sf.registered = true;
    sf.object_from_depth = rep.workbench_from_part.Inverse();
    const Pose from_key = m.frames[m.last_key].object_from_depth.Inverse() * sf.object_from_depth;
    sf.keyframe =
        from_key.AngleRad() * 180 / M_PI >= m.o.keyframe_deg || from_key.translation().norm() >= m.o.keyframe_m;
  }
  m.lost_run = 0;
  m.frames.push_back(sf);
  m.part_depth.push_back(std::move(depth));
  m.colors.push_back(color ? color->image : Image());
  m.Accumulate(kc, sf.object_from_depth);
  if (sf.keyframe) {
    m.last_key = m.frames.size() - 1;
    m.RebuildModel();
    m.key_clouds[m.frames.size() - 1] = std::move(kc);
  }
  m.register_s += Seconds(t0);
  return m.frames.back();
}

std::vector<Pose> OptimizePoseGraph(std::vector<Pose> x, const std::vector<PoseEdge>& edges, int iterations) {
  const int n = static_cast<int>(x.size());
  if (n < 2 || edges.empty()) return x;
  auto residual = [](const Pose& xi, const Pose& xj, const PoseEdge& edge) -> Eigen::Matrix<double, 6, 1> {
    const Pose e = edge.i_from_j.Inverse() * (xi.Inverse() * xj);
    const Eigen::AngleAxisd aa(e.rotation());
    Eigen::Matrix<double, 6, 1> r;
    r.head<3>() = e * edge.anchor - edge.anchor;
    r.tail<3>() = edge.lever_m * aa.angle() * aa.axis();
    return r;
  };
  auto perturb = [](const Pose& p, int k, double h) {
    Eigen::Matrix<double, 6, 1> dlt = Eigen::Matrix<double, 6, 1>::Zero();
    dlt[k] = h;
    const Eigen::Vector3d w = dlt.tail<3>();
    const Eigen::Quaterniond q =
        w.norm() > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized())) : Eigen::Quaterniond::Identity();
    return p * Pose(q, dlt.head<3>());
  };
  const int dim = 6 * (n - 1);  // node 0 held fixed
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd h = Eigen::MatrixXd::Zero(dim, dim);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(dim);
    for (const PoseEdge& e : edges) {
      const Eigen::Matrix<double, 6, 1> r0 = residual(x[e.i], x[e.j], e);
      Eigen::Matrix<double, 6, 12> jac;
      const double step = 1e-6;
      for (int k = 0; k < 6; ++k) {
        jac.col(k) = (residual(perturb(x[e.i], k, step), x[e.j], e) - r0) / step;
        jac.col(6 + k) = (residual(x[e.i], perturb(x[e.j], k, step), e) - r0) / step;
      }
      const int node[2] = {e.i, e.j};
      for (int a = 0; a < 2; ++a) {
        if (node[a] == 0) continue;
        const int ra = 6 * (node[a] - 1);
        g.segment<6>(ra) += e.weight * jac.block<6, 6>(0, 6 * a).transpose() * r0;
        for (int b = 0; b < 2; ++b) {
          if (node[b] == 0) continue;
          h.block<6, 6>(ra, 6 * (node[b] - 1)) +=
              e.weight * jac.block<6, 6>(0, 6 * a).transpose() * jac.block<6, 6>(0, 6 * b);
        }
      }
    }
    h.diagonal().array() += 1e-9;
    const Eigen::VectorXd dx = h.ldlt().solve(-g);
    if (!dx.allFinite()) break;
    for (int i = 1; i < n; ++i) {
      Pose p = x[i];
      const Eigen::Matrix<double, 6, 1> di = dx.segment<6>(6 * (i - 1));
      const Eigen::Vector3d w = di.tail<3>();
      const Eigen::Quaterniond q = w.norm() > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized()))
                                                : Eigen::Quaterniond::Identity();
      x[i] = p * Pose(q, di.head<3>());
    }
    if (dx.cwiseAbs().maxCoeff() < 1e-9) break;
  }
  return x;
}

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

ScanResult Scanner::Finish() {
  Impl& m = *impl_;
  ScanResult res;
  res.register_s = m.register_s;
  std::vector<size_t> keys;
  size_t registered = 0;
  for (size_t i = 0; i < m.frames.size(); ++i) {
    registered += m.frames[i].registered;
    if (m.frames[i].keyframe) keys.push_back(i);
  }
  if (static_cast<int>(registered) < m.o.min_frames) {
    throw InputError({"", 0, 0, "scan frames"},
                     "too few frames: " + std::to_string(registered) + " of " + std::to_string(m.frames.size()) +
                         " registered, at least " + std::to_string(m.o.min_frames) + " are needed to make a model" +
                         (m.lost ? " (" + m.lost_reason + ")" : ""));
  }
  res.keyframes = static_cast<int>(keys.size());

  // 1. Pose graph over the keyframes: consecutive ones chained as registered, and every pair that
  //    sees the part from similar directions registered to each other directly.
  auto t0 = std::chrono::steady_clock::now();
  std::vector<Pose> nodes;
  for (size_t k : keys) nodes.push_back(m.frames[k].object_from_depth);
  std::vector<PoseEdge> edges;
  // Errors are measured at the part: its centre (a little above the bench origin) in each frame.
  auto anchor = [&](size_t node) -> Eigen::Vector3d { return nodes[node].Inverse() * Eigen::Vector3d(0, 0, 0.03); };
  for (size_t a = 0; a + 1 < keys.size(); ++a) {
    edges.push_back(
        {static_cast<int>(a), static_cast<int>(a + 1), nodes[a].Inverse() * nodes[a + 1], 1.0, anchor(a + 1)});
  }
  std::vector<size_t> loop_begin;
  tracking::AlignOptions accept;
  accept.min_inlier_fraction = m.o.min_inlier_fraction;
  accept.max_rmse_m = m.o.max_rmse_m;
  for (size_t a = 0; a < keys.size(); ++a) {
    std::shared_ptr<const tracking::PartModel> model_a;
    for (size_t b = a + 2; b < keys.size(); ++b) {
      const Eigen::Vector3d za = nodes[a].rotation() * Eigen::Vector3d::UnitZ(),
                            zb = nodes[b].rotation() * Eigen::Vector3d::UnitZ();
      if (std::acos(std::clamp(za.dot(zb), -1.0, 1.0)) * 180 / M_PI > m.o.loop_max_deg) continue;
      const KeyCloud& ca = m.key_clouds.at(keys[a]);
      const KeyCloud& cb = m.key_clouds.at(keys[b]);
      if (!model_a) model_a = tracking::PartModel::FromPoints(ca.points, ca.normals, ScanModelOptions(m.o), false);
      tracking::SceneCloud scene;
      scene.points = cb.points, scene.normals = cb.normals;
      scene.viewpoint = Eigen::Vector3f::Zero();
      scene.valid_in_region = static_cast<int>(cb.points.size());
      const Pose b_from_a_chain = nodes[b].Inverse() * nodes[a];
      tracking::AlignReport rep = tracking::RefineIcp(*model_a, scene, b_from_a_chain, ScanIcp(0.015), accept);
      rep = tracking::RefineIcp(*model_a, scene, rep.workbench_from_part, ScanIcp(), accept);
      if (!rep.success) continue;
      const Pose a_from_b = rep.workbench_from_part.Inverse();
      if ((b_from_a_chain * a_from_b).translation().norm() > 0.02) continue;  // a wrong fit, not drift
      loop_begin.push_back(edges.size());
      edges.push_back({static_cast<int>(a), static_cast<int>(b), a_from_b, 1.0, anchor(b)});
    }
  }
  res.loop_edges = static_cast<int>(loop_begin.size());
  auto loop_residual = [&](const std::vector<Pose>& x) {
    double s = 0;
    for (size_t e : loop_begin) {
      const PoseEdge& pe = edges[e];
      s += MeanDisplacement(pe.i_from_j, x[pe.i].Inverse() * x[pe.j], m.key_clouds.at(keys[pe.j]).points);
    }
    return loop_begin.empty() ? 0.0 : s / static_cast<double>(loop_begin.size());
  };
  res.loop_residual_before_m = loop_residual(nodes);
  const std::vector<Pose> refined = OptimizePoseGraph(nodes, edges);
  res.loop_residual_after_m = loop_residual(refined);
  // Every frame moves with the keyframe before it.
  {
    size_t key = 0;
    Pose correction;
    for (size_t i = 0; i < m.frames.size(); ++i) {
      if (key < keys.size() && keys[key] == i) {
        correction = refined[key] * nodes[key].Inverse();
        ++key;
      }
      if (m.frames[i].registered) m.frames[i].object_from_depth = correction * m.frames[i].object_from_depth;
    }
  }
  res.graph_s = Seconds(t0);

  // 2. Fusion of the part's readings, and the surface.
  t0 = std::chrono::steady_clock::now();
  TsdfFusion fusion(m.k, m.o.fusion);
  for (size_t i = 0; i < m.frames.size(); ++i) {
    if (!m.frames[i].registered) continue;
    DepthFrame f;
    f.index = m.frames[i].index;
    f.width = m.k.width, f.height = m.k.height;
    f.intrinsics = m.k;
    f.depth_mm = m.part_depth[i];
    fusion.Integrate(f, m.frames[i].object_from_depth);
  }
  res.integrate_s = fusion.integrate_seconds();
  t0 = std::chrono::steady_clock::now();
  res.tsdf_mesh.source = "scan (TSDF)";
  res.tsdf_mesh.primitives.push_back(fusion.ExtractMesh());
  res.surface_s = Seconds(t0);
  res.surface = fusion.SurfaceOf(res.tsdf_mesh.primitives[0]);

  // 3. The mesh.
  t0 = std::chrono::steady_clock::now();
  MeshPrimitive prim =
      PoissonMesh(res.surface, m.o.poisson_depth, m.o.fill_base ? std::optional<float>(0.0f) : std::nullopt);
  res.watertight = OpenEdges(prim) == 0;
  res.mesh_s = Seconds(t0);

  // 4. Vertex colours: the mean over the colour frames that see a vertex (its depth agrees with
  //    the part's reading there), weighted by how squarely they see it.
  t0 = std::chrono::steady_clock::now();
  if (m.color_camera) {
    std::vector<size_t> with_color;
    for (size_t i = 0; i < m.frames.size(); ++i) {
      if (m.frames[i].registered && !m.colors[i].empty()) with_color.push_back(i);
    }
    const size_t step = std::max<size_t>(1, with_color.size() / 24);
    std::vector<Eigen::Vector4d> sum(prim.positions.size(), Eigen::Vector4d::Zero());
    for (size_t c = 0; c < with_color.size(); c += step) {
      const size_t i = with_color[c];
      const Pose depth_from_object = m.frames[i].object_from_depth.Inverse();
      const Pose camera_from_object = m.color_camera->depth_from_camera.Inverse() * depth_from_object;
      const Image& img = m.colors[i];
      const PinholeCamera& ck = m.color_camera->intrinsics;
      for (size_t v = 0; v < prim.positions.size(); ++v) {
        const Eigen::Vector3d pd = depth_from_object * prim.positions[v].cast<double>();
        if (pd.z() <= 0) continue;
        const Eigen::Vector3d nd = depth_from_object.rotation() * prim.normals[v].cast<double>();
        const double facing = -nd.dot(pd.normalized());
        if (facing < 0.2) continue;
        const Eigen::Vector2d px = m.k.Project(pd);
        const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
        if (x < 0 || y < 0 || x >= m.k.width || y >= m.k.height) continue;
        const uint16_t mm = m.part_depth[i][static_cast<size_t>(y) * m.k.width + x];
        if (mm == 0 || std::abs(mm * 0.001 - pd.z()) > 0.006) continue;
        const Eigen::Vector3d pc = camera_from_object * prim.positions[v].cast<double>();
        if (pc.z() <= 0) continue;
        const Eigen::Vector2d q = ck.Project(pc);
        const int qx = static_cast<int>(q.x()), qy = static_cast<int>(q.y());
        if (qx < 0 || qy < 0 || qx >= img.width || qy >= img.height) continue;
        const uint8_t* rgba = img.at(qx, qy);
        sum[v] += facing * Eigen::Vector4d(rgba[0] / 255.0, rgba[1] / 255.0, rgba[2] / 255.0, 1.0);
      }
    }
    // Unseen vertices (the base, the band the bench crop removed) take their seen neighbours'
    // colour, spreading over the mesh a ring at a time; what stays unreached is grey.
    std::vector<Eigen::Vector4d> mean(sum.size(), Eigen::Vector4d::Zero());
    for (size_t v = 0; v < sum.size(); ++v) {
      if (sum[v].w() > 0) mean[v] = Eigen::Vector4d((sum[v].head<3>() / sum[v].w()).homogeneous());
    }
    for (int ring = 0; ring < 40; ++ring) {
      std::vector<Eigen::Vector4d> grow(sum.size(), Eigen::Vector4d::Zero());
      for (size_t t = 0; t + 2 < prim.indices.size(); t += 3) {
        for (int a = 0; a < 3; ++a) {
          const uint32_t va = prim.indices[t + a];
          if (mean[va].w() > 0) continue;
          for (int b = 1; b < 3; ++b) {
            const uint32_t vb = prim.indices[t + (a + b) % 3];
            if (mean[vb].w() > 0) grow[va] += mean[vb];
          }
        }
      }
      bool any = false;
      for (size_t v = 0; v < sum.size(); ++v) {
        if (grow[v].w() > 0) mean[v] = grow[v] / grow[v].w(), any = true;
      }
      if (!any) break;
    }
    prim.colors.resize(prim.positions.size());
    for (size_t v = 0; v < sum.size(); ++v) {
      prim.colors[v] =
          mean[v].w() > 0 ? Eigen::Vector4f(mean[v].cast<float>()) : Eigen::Vector4f(0.5f, 0.5f, 0.5f, 1.0f);
    }
  }
  res.color_s = Seconds(t0);
  res.mesh.source = "scan";
  res.mesh.primitives.push_back(std::move(prim));

  // 5. Complete? Coverage: the largest gap between the views' directions around the vertical axis.
  std::vector<double> az;
  for (const ScanFrame& f : m.frames) {
    if (!f.registered) continue;
    const Eigen::Vector3d c = f.object_from_depth.translation();
    az.push_back(std::atan2(c.y(), c.x()) * 180 / M_PI);
    if (f.method == "fpfh") ++res.fallbacks;
  }
  std::sort(az.begin(), az.end());
  double gap = 360 - (az.back() - az.front());
  for (size_t i = 1; i < az.size(); ++i) gap = std::max(gap, az[i] - az[i - 1]);
  res.coverage_deg = 360 - gap;
  res.frames = m.frames;
  if (m.lost) {
    res.reason = m.lost_reason;
  } else if (res.coverage_deg < m.o.min_coverage_deg) {
    char buf[200];
    std::snprintf(buf,
                  sizeof buf,
                  "the views cover %.0f degrees around the part (at least %.0f wanted): a side is unseen",
                  res.coverage_deg,
                  m.o.min_coverage_deg);
    res.reason = buf;
  }
  res.complete = res.reason.empty();
  return res;
}

}  // namespace sar::recon
