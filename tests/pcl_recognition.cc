// PCL's stock recognition pipeline (pcl_recognition.h): VFH for which part, ISS3D + SHOT +
// RANSAC + ICP for where.
#include "pcl_recognition.h"

#include <pcl/console/print.h>
#include <pcl/features/shot_omp.h>
#include <pcl/features/vfh.h>
#include <pcl/filters/uniform_sampling.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/correspondence_rejection_sample_consensus.h>
#include <pcl/registration/icp.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <sstream>

#include "sar/core/stats.h"
#include "sar/registration/cloud.h"

namespace sar::bench {
namespace {

using Xyz = pcl::PointCloud<pcl::PointXYZ>;
using Normals = pcl::PointCloud<pcl::Normal>;
using Shot = pcl::PointCloud<pcl::SHOT352>;
constexpr int kViews = 80;
constexpr double kResolution = 0.0025;  // the recognizer's voxel

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

Xyz::Ptr ToXyz(const std::vector<Eigen::Vector3f>& p) {
  Xyz::Ptr c(new Xyz);
  c->resize(p.size());
  for (size_t i = 0; i < p.size(); ++i) (*c)[i].getVector3fMap() = p[i];
  return c;
}
Normals::Ptr ToNormals(const std::vector<Eigen::Vector3f>& n) {
  Normals::Ptr c(new Normals);
  c->resize(n.size());
  for (size_t i = 0; i < n.size(); ++i) (*c)[i].getNormalVector3fMap() = n[i];
  return c;
}

std::vector<float> Vfh(const registration::Cloud& c) {
  const Xyz::Ptr xyz = ToXyz(c.points);
  pcl::VFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::VFHSignature308> vfh;
  vfh.setInputCloud(xyz);
  vfh.setInputNormals(ToNormals(c.normals));
  vfh.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  vfh.setViewPoint(c.viewpoint.x(), c.viewpoint.y(), c.viewpoint.z());
  pcl::PointCloud<pcl::VFHSignature308> out;
  vfh.compute(out);
  return out.empty() ? std::vector<float>(308, 0) : std::vector<float>(out[0].histogram, out[0].histogram + 308);
}

double ChiSquare(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double s = a[i] + b[i];
    if (s > 0) d += (a[i] - b[i]) * (a[i] - b[i]) / s;
  }
  return d;
}

// Keypoints one per 5 mm cell (pcl::UniformSampling, as PCL's correspondence-grouping tutorial
// takes them: ISS3D, the seed's, with the documentation's radii and thresholds gave the models
// 1 to 48 keypoints, too few for RANSAC on the small parts) and their SHOT352 descriptors.
struct Local {
  Xyz::Ptr keypoints{new Xyz};
  Shot::Ptr shot{new Shot};
};
Local KeypointsAndShot(const Xyz::Ptr& cloud, const Normals::Ptr& normals) {
  Local l;
  pcl::UniformSampling<pcl::PointXYZ> us;
  us.setRadiusSearch(0.005);
  us.setInputCloud(cloud);
  us.filter(*l.keypoints);
  if (l.keypoints->empty()) return l;
  pcl::SHOTEstimationOMP<pcl::PointXYZ, pcl::Normal, pcl::SHOT352> shot;
  shot.setNumberOfThreads(2);
  shot.setRadiusSearch(0.02);
  shot.setInputCloud(l.keypoints);
  shot.setSearchSurface(cloud);
  shot.setInputNormals(normals);
  shot.compute(*l.shot);
  return l;
}

}  // namespace

struct PclRecognition::Impl {
  struct View {
    int part = 0;
    std::vector<float> vfh;
  };
  struct PartData {
    std::string name;
    std::shared_ptr<const registration::Model> model;
    Xyz::Ptr points;
    Local local;
    pcl::KdTreeFLANN<pcl::SHOT352> shot_tree;
  };
  Eigen::Vector3f viewpoint;
  std::vector<View> views;
  std::vector<std::unique_ptr<PartData>> parts;
  double threshold = 0;
};

PeerSegments SegmentForPeer(const DepthFrame& frame,
                            int pooled,
                            const tracking::BenchRecognizer& ours,
                            tracking::BenchRecognition* out) {
  const auto t0 = std::chrono::steady_clock::now();
  PeerSegments seg;
  seg.foreground = ours.Foreground(frame, pooled);
  out->foreground_points = static_cast<int>(seg.foreground.size());
  seg.clusters =
      registration::EuclideanClusters(seg.foreground, ours.options().cluster_m, ours.options().min_object_points);
  out->clusters = static_cast<int>(seg.clusters.size());
  out->segment_s = Since(t0);
  return seg;
}

PclRecognition::PclRecognition(const PinholeCamera& /*k*/,
                               const Pose& workbench_from_depth,
                               const std::vector<tracking::KnownPart>& parts)
    : impl_(std::make_unique<Impl>()) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);  // RANSAC's and ICP's failures are counted, not printed
  impl_->viewpoint = workbench_from_depth.translation().cast<float>();
  const double distance = workbench_from_depth.translation().norm();
  for (size_t p = 0; p < parts.size(); ++p) {
    const registration::Model& m = *parts[p].model;
    auto d = std::make_unique<Impl::PartData>();
    d->name = parts[p].name;
    d->model = parts[p].model;
    d->points = ToXyz(m.points());
    d->local = KeypointsAndShot(d->points, ToNormals(m.normals()));
    if (!d->local.shot->empty()) d->shot_tree.setInputCloud(d->local.shot);
    // The views: viewpoints on a sphere (a Fibonacci spiral), each keeping the points facing it
    // that a z-buffer of 2.5 mm cells (each point splatted over its neighbours) does not hide.
    const Eigen::Vector3f centre = m.bounds().center();
    for (int v = 0; v < kViews; ++v) {
      const double z = 1 - (2.0 * v + 1) / kViews, r = std::sqrt(1 - z * z), a = v * M_PI * (3 - std::sqrt(5.0));
      const Eigen::Vector3f dir(
          static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), static_cast<float>(z));
      const Eigen::Vector3f ex = dir.unitOrthogonal(), ey = dir.cross(ex);
      std::map<std::pair<int, int>, float> nearest;  // cell -> the highest depth along dir
      auto cell = [&](const Eigen::Vector3f& q) {
        return std::make_pair(static_cast<int>(std::floor(ex.dot(q) / kResolution)),
                              static_cast<int>(std::floor(ey.dot(q) / kResolution)));
      };
      for (const Eigen::Vector3f& q : m.points()) {
        const auto c = cell(q - centre);
        const float h = dir.dot(q - centre);
        for (int dx = -1; dx <= 1; ++dx)
          for (int dy = -1; dy <= 1; ++dy) {
            auto [it, fresh] = nearest.try_emplace({c.first + dx, c.second + dy}, h);
            if (!fresh) it->second = std::max(it->second, h);
          }
      }
      std::vector<Eigen::Vector3f> seen;
      for (size_t i = 0; i < m.points().size(); ++i) {
        const Eigen::Vector3f q = m.points()[i] - centre;
        if (m.normals()[i].dot(dir) < 0.1f) continue;
        if (dir.dot(q) < nearest[cell(q)] - 0.003f) continue;
        seen.push_back(m.points()[i]);
      }
      registration::Cloud view;
      for (int i : registration::VoxelSubsampleIndices(seen, kResolution))
        view.points.push_back(seen[static_cast<size_t>(i)]);
      if (view.points.size() < 10) continue;
      view.viewpoint = centre + static_cast<float>(distance) * dir;
      registration::EstimateNormals(&view, 0.01, view.viewpoint);
      impl_->views.push_back({static_cast<int>(p), Vfh(view)});
    }
    impl_->parts.push_back(std::move(d));
  }
  // The threshold: twice the 95th percentile of each view's distance to the nearest other view
  // of its own part.
  std::vector<double> loo;
  for (size_t i = 0; i < impl_->views.size(); ++i) {
    double best = 1e30;
    for (size_t j = 0; j < impl_->views.size(); ++j) {
      if (i != j && impl_->views[i].part == impl_->views[j].part)
        best = std::min(best, ChiSquare(impl_->views[i].vfh, impl_->views[j].vfh));
    }
    loo.push_back(best);
  }
  impl_->threshold = 2 * Percentile(loo, 0.95);
}

PclRecognition::~PclRecognition() = default;

std::string PclRecognition::Describe() const {
  std::ostringstream os;
  os << impl_->views.size() << " VFH views, chi-square threshold " << impl_->threshold
     << "; uniform keypoints + SHOT352 (";
  for (size_t i = 0; i < impl_->parts.size(); ++i)
    os << (i ? ", " : "") << impl_->parts[i]->name << " " << impl_->parts[i]->local.keypoints->size();
  os << " keypoints) + RANSAC 5 mm + ICP 1 cm";
  return os.str();
}

tracking::BenchRecognition PclRecognition::Recognize(const DepthFrame& frame,
                                                     int pooled,
                                                     const tracking::BenchRecognizer& ours) const {
  using tracking::RecognizedObject;
  tracking::BenchRecognition out;
  const PeerSegments seg = SegmentForPeer(frame, pooled, ours, &out);
  const std::vector<Eigen::Vector3f>& fg = seg.foreground;
  const std::vector<std::vector<int>>& clusters = seg.clusters;
  for (const std::vector<int>& idx : clusters) {
    auto t1 = std::chrono::steady_clock::now();
    registration::Cloud c;
    c.viewpoint = impl_->viewpoint;
    for (int i : idx) c.points.push_back(fg[static_cast<size_t>(i)]);
    registration::EstimateNormals(&c, ours.options().normal_radius_m, c.viewpoint);
    RecognizedObject o;
    for (const Eigen::Vector3f& p : c.points) o.box.extend(p.cast<double>());
    o.points = static_cast<int>(c.points.size());
    // Which part: the nearest training view.
    const std::vector<float> h = Vfh(c);
    int best = -1;
    double best_d = 1e30;
    for (size_t v = 0; v < impl_->views.size(); ++v) {
      const double d = ChiSquare(h, impl_->views[v].vfh);
      if (d < best_d) best_d = d, best = static_cast<int>(v);
    }
    if (best < 0 || best_d > impl_->threshold) {
      o.kind = RecognizedObject::Kind::kUnknown;
      o.reason = "no training view near enough";
      out.search_s += Since(t1);
      out.objects.push_back(o);
      continue;
    }
    const Impl::PartData& part = *impl_->parts[static_cast<size_t>(impl_->views[static_cast<size_t>(best)].part)];
    o.kind = RecognizedObject::Kind::kPart;
    o.part = part.name;
    o.confidence = 1 - best_d / impl_->threshold;
    // Where: SHOT matches, RANSAC, ICP.
    const Xyz::Ptr scene = ToXyz(c.points);
    const Local local = KeypointsAndShot(scene, ToNormals(c.normals));
    pcl::CorrespondencesPtr matches(new pcl::Correspondences);
    if (!part.local.shot->empty()) {
      for (size_t i = 0; i < local.shot->size(); ++i) {
        if (!std::isfinite((*local.shot)[i].descriptor[0])) continue;
        std::vector<int> k(1);
        std::vector<float> d(1);
        if (part.shot_tree.nearestKSearch((*local.shot)[i], 1, k, d) == 1)
          matches->emplace_back(k[0], static_cast<int>(i), d[0]);
      }
    }
    o.rmse_m = -1;  // no pose
    if (matches->size() >= 3) {
      pcl::registration::CorrespondenceRejectorSampleConsensus<pcl::PointXYZ> ransac;
      ransac.setInputSource(part.local.keypoints);
      ransac.setInputTarget(local.keypoints);
      ransac.setInlierThreshold(0.005);
      ransac.setMaximumIterations(5000);
      ransac.setInputCorrespondences(matches);
      pcl::Correspondences inliers;
      ransac.getCorrespondences(inliers);
      if (inliers.size() >= 3) {
        pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
        icp.setInputSource(part.points);
        icp.setInputTarget(scene);
        icp.setMaxCorrespondenceDistance(0.01);
        icp.setMaximumIterations(50);
        Xyz aligned;
        icp.align(aligned, ransac.getBestTransformation());
        o.workbench_from_part = Pose::FromMatrix(icp.getFinalTransformation().cast<double>());
        o.rmse_m = std::sqrt(icp.getFitnessScore());
      }
    }
    std::ostringstream os;
    os << "the " << part.name << " (VFH distance " << best_d << "), " << matches->size() << " SHOT matches"
       << (o.rmse_m < 0 ? ", no pose" : "");
    o.reason = os.str();
    out.search_s += Since(t1);
    out.objects.push_back(o);
  }
  return out;
}

}  // namespace sar::bench
