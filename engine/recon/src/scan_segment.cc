// The scanner's segmentation: the bench plane, the scan region, the part's cluster (scan_steps.h).
#include <pcl/ModelCoefficients.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <cmath>

#include "scan_steps.h"

namespace sar::recon::scan {
namespace {

using PclCloud = pcl::PointCloud<pcl::PointXYZ>;

// 1. The bench plane (RANSAC), oriented towards the sensor; with a prediction, a plane within 20
//    degrees of where the object frame's z = 0 plane should be.
std::optional<BenchPlane> FindBench(const PclCloud::Ptr& cloud,
                                    const ScanOptions& o,
                                    const std::optional<Pose>& predicted_object_from_depth) {
  pcl::SACSegmentation<pcl::PointXYZ> sac;
  sac.setOptimizeCoefficients(true);
  sac.setMethodType(pcl::SAC_RANSAC);
  sac.setDistanceThreshold(o.plane_distance_m * 0.5);
  sac.setMaxIterations(200);
  if (!predicted_object_from_depth) {
    sac.setModelType(pcl::SACMODEL_PLANE);
  } else {
    const Eigen::Vector3f up = Rotate(predicted_object_from_depth->Inverse(), Eigen::Vector3f::UnitZ());
    sac.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
    sac.setAxis(up);
    sac.setEpsAngle(20.0 * M_PI / 180);
  }
  sac.setInputCloud(cloud);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coef;
  sac.segment(inliers, coef);
  if (inliers.indices.size() < 300 || coef.values.size() != 4) return std::nullopt;
  BenchPlane b;
  b.n = Eigen::Vector3f(coef.values[0], coef.values[1], coef.values[2]);
  b.d = coef.values[3];
  const float len = b.n.norm();
  b.n /= len, b.d /= len;
  if (b.d < 0) b.n = -b.n, b.d = -b.d;  // the sensor (origin) on the positive side
  return b;
}

// 2. Above the bench, inside the scan region (around the part's predicted place), not background.
std::vector<int> AboveBench(const Readings& r,
                            const BenchPlane& bench,
                            const ScanOptions& o,
                            const std::optional<Pose>& predicted_object_from_depth) {
  const Eigen::AlignedBox3f region = o.fusion.region.cast<float>();
  const float top = region.max().z();
  std::vector<int> above;
  for (size_t i = 0; i < r.points.size(); ++i) {
    const float h = bench.Height(r.points[i]);
    if (h < o.plane_distance_m || h > top || r.background[i]) continue;
    if (predicted_object_from_depth) {
      const Eigen::Vector3f q = Transform(*predicted_object_from_depth, r.points[i]);
      if (q.x() < region.min().x() || q.y() < region.min().y() || q.x() > region.max().x() || q.y() > region.max().y())
        continue;
    }
    above.push_back(static_cast<int>(i));
  }
  return above;
}

// 3. The part's clusters (Euclidean clustering). With a prediction the readings are already
//    cropped to the scan region round the part, and every cluster is the part (a tray whose floor
//    lies within the bench tolerance falls apart into its walls). Without one (the first view),
//    the largest, and every cluster with a point inside the scan region placed on the bench under
//    the largest's centre. Indices into `above`.
std::vector<int> PartClusters(const PclCloud& cloud,
                              const std::vector<int>& above,
                              const BenchPlane& bench,
                              const ScanOptions& o,
                              bool whole_region) {
  PclCloud::Ptr part(new PclCloud);
  for (int i : above) part->push_back(cloud.points[i]);
  std::vector<pcl::PointIndices> clusters;
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(o.cluster_tolerance_m);
  ec.setMinClusterSize(o.min_cluster_points);
  ec.setMaxClusterSize(static_cast<int>(part->size()));
  ec.setSearchMethod(tree);
  ec.setInputCloud(part);
  ec.extract(clusters);
  if (clusters.empty()) return {};
  std::sort(clusters.begin(), clusters.end(), [](const auto& a, const auto& b) {
    return a.indices.size() > b.indices.size();
  });
  auto point = [&](int j) { return Eigen::Vector3f(part->points[j].x, part->points[j].y, part->points[j].z); };
  std::vector<Eigen::Vector3f> largest;
  for (int j : clusters[0].indices) largest.push_back(point(j));
  const Pose object_from_depth = ObjectFrameOfFirstView(largest, bench).Inverse();
  const Eigen::AlignedBox3f region = o.fusion.region.cast<float>();
  std::vector<int> kept;
  for (size_t c = 0; c < clusters.size(); ++c) {
    bool inside = c == 0 || whole_region;
    for (size_t k = 0; k < clusters[c].indices.size() && !inside; k += 4) {
      const Eigen::Vector3f q = Transform(object_from_depth, point(clusters[c].indices[k]));
      inside = q.x() >= region.min().x() && q.y() >= region.min().y() && q.x() <= region.max().x() &&
               q.y() <= region.max().y();
    }
    if (inside) kept.insert(kept.end(), clusters[c].indices.begin(), clusters[c].indices.end());
  }
  return kept;
}

}  // namespace

Segment SegmentPart(const DepthFrame& f,
                    const Readings& r,
                    const std::vector<Eigen::Vector3f>& rays,
                    const ScanOptions& o,
                    const std::optional<Pose>& predicted_object_from_depth) {
  Segment s;
  if (r.points.size() < 500) {
    s.failure = "almost no depth readings (" + std::to_string(r.points.size()) + ")";
    return s;
  }
  PclCloud::Ptr cloud(new PclCloud);
  for (const auto& p : r.points) cloud->push_back({p.x(), p.y(), p.z()});
  const std::optional<BenchPlane> bench = FindBench(cloud, o, predicted_object_from_depth);
  if (!bench) {
    s.failure = "the bench plane was not found";
    return s;
  }
  s.bench = *bench;
  const std::vector<int> above = AboveBench(r, s.bench, o, predicted_object_from_depth);
  if (static_cast<int>(above.size()) < o.min_cluster_points) {
    s.failure = "nothing stands on the bench inside the scan region (" + std::to_string(above.size()) + " readings)";
    return s;
  }
  const std::vector<int> best = PartClusters(*cloud, above, s.bench, o, predicted_object_from_depth.has_value());
  if (best.empty()) {
    s.failure = "no cluster of at least " + std::to_string(o.min_cluster_points) + " readings above the bench";
    return s;
  }
  // The part's readings at full resolution: the 2 x 2 block each clustered reading stands for,
  // above the bench.
  std::vector<uint8_t> mask(rays.size(), 0);
  for (int j : best) {
    const int i = above[j];
    s.points.push_back(r.points[i]);
    const int px = r.pixel[i];
    mask[px] = 1;
    if ((px % f.width) + 1 < f.width) mask[px + 1] = 1;
    if (px + f.width < static_cast<int>(mask.size())) mask[px + f.width] = 1;
    if ((px % f.width) + 1 < f.width && px + f.width + 1 < static_cast<int>(mask.size())) mask[px + f.width + 1] = 1;
  }
  s.depth_mm.assign(rays.size(), 0);
  for (size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i] || f.depth_mm[i] == 0 || rays[i].z() == 0) continue;
    if (s.bench.Height(rays[i] * (f.depth_mm[i] * 0.001f)) < o.plane_distance_m) continue;
    s.depth_mm[i] = f.depth_mm[i];
    ++s.part_points;
  }
  return s;
}

Pose ObjectFrameOfFirstView(const std::vector<Eigen::Vector3f>& pts, const BenchPlane& bench) {
  Eigen::Vector3f c = Eigen::Vector3f::Zero();
  for (const auto& p : pts) c += p;
  c /= static_cast<float>(pts.size());
  const Eigen::Vector3f n = bench.n;
  const Eigen::Vector3f origin = c - bench.Height(c) * n;
  Eigen::Vector3f x = Eigen::Vector3f::UnitX() - n.x() * n;
  x.normalize();
  Eigen::Matrix3d rot;
  rot.col(0) = x.cast<double>(), rot.col(1) = n.cross(x).cast<double>(), rot.col(2) = n.cast<double>();
  return Pose(rot, origin.cast<double>());
}

double TiltFromBench(const Pose& object_from_depth, const BenchPlane& bench) {
  const Eigen::Vector3d up = object_from_depth.rotation() * bench.n.cast<double>();
  return std::acos(std::clamp(up.z(), -1.0, 1.0)) * 180 / M_PI;
}

Pose OntoBench(const Pose& object_from_depth,
               const BenchPlane& bench,
               const std::vector<Eigen::Vector3f>& part_points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : part_points) c += p.cast<double>();
  if (!part_points.empty()) c /= static_cast<double>(part_points.size());
  const Eigen::Vector3d centre = object_from_depth * c;  // object frame
  const Eigen::Vector3d up = object_from_depth.rotation() * bench.n.cast<double>();
  const Eigen::Quaterniond level = Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ());
  // Levelled about the centre, then the bench's point below the sensor lowered or raised onto z = 0.
  Pose out(level * object_from_depth.rotation(), level * (object_from_depth.translation() - centre) + centre);
  const Eigen::Vector3d on_bench = out * (-bench.d * bench.n).cast<double>();
  out = Pose(out.rotation(), out.translation() - Eigen::Vector3d(0, 0, on_bench.z()));
  return out;
}

}  // namespace sar::recon::scan
