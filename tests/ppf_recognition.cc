// Point-pair features as PCL implements them (ppf_recognition.h).
#include "ppf_recognition.h"

#include <pcl/console/print.h>
#include <pcl/features/ppf.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/ppf_registration.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <sstream>

#include "pcl_recognition.h"
#include "sar/registration/cloud.h"

namespace sar::bench {
namespace {

using Cloud = pcl::PointCloud<pcl::PointNormal>;
constexpr double kCell = 0.0025;  // the z-buffer's cells, the recognizer's voxel

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

Cloud::Ptr ToCloud(const std::vector<Eigen::Vector3f>& p, const std::vector<Eigen::Vector3f>& n) {
  Cloud::Ptr c(new Cloud);
  c->resize(p.size());
  for (size_t i = 0; i < p.size(); ++i) (*c)[i].getVector3fMap() = p[i], (*c)[i].getNormalVector3fMap() = n[i];
  return c;
}

}  // namespace

struct PpfRecognition::Impl {
  struct PartData {
    std::string name;
    std::shared_ptr<const registration::Model> model;
    Cloud::Ptr points;                      // thinned at `voxel`, model frame
    std::vector<Eigen::Vector3f> sparse_p;  // one per 2.5 mm voxel, for the scores
    std::vector<Eigen::Vector3f> sparse_n;
    pcl::PPFHashMapSearch::Ptr hash;
    double diameter = 0, voxel = 0;
    float smallest_side = 0;
  };
  PpfSettings settings;
  Eigen::Vector3f viewpoint;
  std::vector<std::unique_ptr<PartData>> parts;
  double train_s = 0;

  // Explained share of `scene` x seen share of the posed part.
  double Score(const PartData& part,
               const Pose& workbench_from_part,
               const std::vector<Eigen::Vector3f>& scene,
               const pcl::KdTreeFLANN<pcl::PointNormal>& tree,
               std::vector<char>* explained) const {
    const float tau = static_cast<float>(settings.explained_m);
    const Eigen::Matrix4f part_from_workbench = workbench_from_part.Inverse().Matrix().cast<float>();
    int hit = 0;
    explained->assign(scene.size(), 0);
    for (size_t i = 0; i < scene.size(); ++i) {
      const Eigen::Vector3f q = (part_from_workbench * scene[i].homogeneous()).head<3>();
      const int k = part.model->Nearest(q);
      if (k >= 0 && (part.model->points()[static_cast<size_t>(k)] - q).norm() <= tau) ++hit, (*explained)[i] = 1;
    }
    // The posed part's points facing the sensor that the part itself does not hide.
    const Eigen::Matrix4f m = workbench_from_part.Matrix().cast<float>();
    const Eigen::Matrix3f rot = m.topLeftCorner<3, 3>();
    std::vector<Eigen::Vector3f> p(part.sparse_p.size());
    Eigen::Vector3f centre = Eigen::Vector3f::Zero();
    for (size_t i = 0; i < p.size(); ++i) p[i] = (m * part.sparse_p[i].homogeneous()).head<3>(), centre += p[i];
    if (p.empty()) return 0;
    centre /= static_cast<float>(p.size());
    const Eigen::Vector3f d = (centre - viewpoint).normalized(), ex = d.unitOrthogonal(), ey = d.cross(ex);
    auto cell = [&](const Eigen::Vector3f& q) {
      return std::make_pair(static_cast<int>(std::floor(ex.dot(q - centre) / kCell)),
                            static_cast<int>(std::floor(ey.dot(q - centre) / kCell)));
    };
    std::map<std::pair<int, int>, float> nearest;  // cell -> the highest towards the sensor
    for (const Eigen::Vector3f& q : p) {
      const auto c = cell(q);
      const float h = -d.dot(q - centre);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
          auto [it, fresh] = nearest.try_emplace({c.first + dx, c.second + dy}, h);
          if (!fresh) it->second = std::max(it->second, h);
        }
    }
    int seen = 0, seen_hit = 0;
    std::vector<int> k(1);
    std::vector<float> d2(1);
    for (size_t i = 0; i < p.size(); ++i) {
      if ((rot * part.sparse_n[i]).dot(viewpoint - p[i]) <= 0) continue;
      if (-d.dot(p[i] - centre) < nearest[cell(p[i])] - 0.003f) continue;
      ++seen;
      pcl::PointNormal x;
      x.getVector3fMap() = p[i];
      if (tree.nearestKSearch(x, 1, k, d2) == 1 && d2[0] <= tau * tau) ++seen_hit;
    }
    if (seen == 0 || scene.empty()) return 0;
    return (1.0 * hit / static_cast<double>(scene.size())) * (1.0 * seen_hit / seen);
  }
};

PpfRecognition::PpfRecognition(const Pose& workbench_from_depth,
                               const std::vector<tracking::KnownPart>& parts,
                               const PpfSettings& settings)
    : impl_(std::make_unique<Impl>()) {
  impl_->settings = settings;
  impl_->viewpoint = workbench_from_depth.translation().cast<float>();
  pcl::console::setVerbosityLevel(
      pcl::console::L_ALWAYS);  // its registrations and ICP that fail are counted, not printed
  const auto t0 = std::chrono::steady_clock::now();
  for (const tracking::KnownPart& kp : parts) {
    auto d = std::make_unique<Impl::PartData>();
    d->name = kp.name;
    d->model = kp.model;
    d->diameter = kp.model->bounds().sizes().norm();
    d->voxel = settings.sampling * d->diameter;
    std::vector<Eigen::Vector3f> p, n;
    for (int i : registration::VoxelSubsampleIndices(kp.model->points(), d->voxel))
      p.push_back(kp.model->points()[static_cast<size_t>(i)]), n.push_back(kp.model->normals()[static_cast<size_t>(i)]);
    d->points = ToCloud(p, n);
    for (int i : registration::VoxelSubsampleIndices(kp.model->points(), kCell)) {
      d->sparse_p.push_back(kp.model->points()[static_cast<size_t>(i)]);
      d->sparse_n.push_back(kp.model->normals()[static_cast<size_t>(i)]);
    }
    d->smallest_side = kp.model->bounds().sizes().minCoeff();
    pcl::PointCloud<pcl::PPFSignature>::Ptr features(new pcl::PointCloud<pcl::PPFSignature>);
    pcl::PPFEstimation<pcl::PointNormal, pcl::PointNormal, pcl::PPFSignature> estimation;
    estimation.setInputCloud(d->points);
    estimation.setInputNormals(d->points);
    estimation.compute(*features);
    d->hash.reset(
        new pcl::PPFHashMapSearch(static_cast<float>(settings.angle_deg * M_PI / 180), static_cast<float>(d->voxel)));
    d->hash->setInputFeatureCloud(features);
    impl_->parts.push_back(std::move(d));
  }
  impl_->train_s = Since(t0);
}

PpfRecognition::~PpfRecognition() = default;

double PpfRecognition::train_s() const { return impl_->train_s; }

std::string PpfRecognition::Describe() const {
  const PpfSettings& s = impl_->settings;
  std::ostringstream os;
  os << "pcl::PPFRegistration, voxel and distance step " << s.sampling << " of the diameter (";
  for (size_t i = 0; i < impl_->parts.size(); ++i)
    os << (i ? ", " : "") << impl_->parts[i]->name << " " << impl_->parts[i]->points->size() << " points";
  os << "), angle step " << s.angle_deg << " deg; every " << s.scene_step << "th scene point a reference; poses within "
     << s.position << " of the diameter and " << s.rotation_deg
     << " deg one; ICP 1 cm, 50 iterations; score explained x seen within " << 1000 * s.explained_m << " mm, at least "
     << s.min_score;
  return os.str();
}

tracking::BenchRecognition PpfRecognition::Recognize(const DepthFrame& frame,
                                                     int pooled,
                                                     const tracking::BenchRecognizer& ours) const {
  using tracking::RecognizedObject;
  const PpfSettings& s = impl_->settings;
  tracking::BenchRecognition out;
  const PeerSegments seg = SegmentForPeer(frame, pooled, ours, &out);
  const std::vector<Eigen::Vector3f>& fg = seg.foreground;
  const std::vector<std::vector<int>>& clusters = seg.clusters;
  for (const std::vector<int>& idx : clusters) {
    auto t1 = std::chrono::steady_clock::now();
    // What is left of a cluster once a part is taken is split again; each piece is searched in
    // turn (at most 4 parts a cluster).
    struct Piece {
      std::vector<Eigen::Vector3f> points;
      bool leftover = false;
    };
    std::vector<Piece> queue(1);
    for (int i : idx) queue[0].points.push_back(fg[static_cast<size_t>(i)]);
    int found = 0;
    while (!queue.empty()) {
      const Piece piece = std::move(queue.back());
      queue.pop_back();
      const std::vector<Eigen::Vector3f>& rest = piece.points;
      registration::Cloud c;
      c.viewpoint = impl_->viewpoint;
      c.points = rest;
      registration::EstimateNormals(&c, ours.options().normal_radius_m, c.viewpoint);
      const Cloud::Ptr whole = ToCloud(c.points, c.normals);  // ICP's target, and the score's tree
      pcl::KdTreeFLANN<pcl::PointNormal> tree;
      tree.setInputCloud(whole);
      Eigen::AlignedBox3f box;
      for (const Eigen::Vector3f& p : c.points) box.extend(p);
      const float extent = box.sizes().maxCoeff();
      double best = -1;
      int best_part = -1;
      Pose best_pose;
      std::vector<char> best_explained;
      for (size_t pi = 0; pi < impl_->parts.size(); ++pi) {
        const Impl::PartData& part = *impl_->parts[pi];
        if (part.smallest_side > extent + ours.options().size_slack_m) continue;
        // The scene thinned at the part's voxel, as its model was.
        std::vector<Eigen::Vector3f> sp, sn;
        for (int i : registration::VoxelSubsampleIndices(c.points, part.voxel))
          sp.push_back(c.points[static_cast<size_t>(i)]), sn.push_back(c.normals[static_cast<size_t>(i)]);
        if (sp.size() < 3) continue;
        pcl::PPFRegistration<pcl::PointNormal, pcl::PointNormal> registration;
        registration.setSceneReferencePointSamplingRate(static_cast<unsigned>(s.scene_step));
        registration.setPositionClusteringThreshold(static_cast<float>(s.position * part.diameter));
        registration.setRotationClusteringThreshold(static_cast<float>(s.rotation_deg * M_PI / 180));
        registration.setSearchMethod(part.hash);
        registration.setInputSource(part.points);
        registration.setInputTarget(ToCloud(sp, sn));
        Cloud aligned;
        registration.align(aligned);
        if (!registration.hasConverged()) continue;
        pcl::IterativeClosestPoint<pcl::PointNormal, pcl::PointNormal> icp;
        icp.setInputSource(part.points);
        icp.setInputTarget(whole);
        icp.setMaxCorrespondenceDistance(0.01);
        icp.setMaximumIterations(50);
        icp.align(aligned, registration.getFinalTransformation());
        const Pose pose = Pose::FromMatrix(icp.getFinalTransformation().cast<double>());
        std::vector<char> explained;
        const double score = impl_->Score(part, pose, c.points, tree, &explained);
        if (score > best) best = score, best_part = static_cast<int>(pi), best_pose = pose, best_explained = explained;
      }
      RecognizedObject o;
      if (best_part < 0 || best < s.min_score) {
        // Nothing fits: an unknown object, unless it is a small piece a part left over.
        if (piece.leftover && static_cast<int>(rest.size()) < ours.options().min_unknown_points) continue;
        o.kind = RecognizedObject::Kind::kUnknown;
        for (const Eigen::Vector3f& p : rest) o.box.extend(p.cast<double>());
        o.points = static_cast<int>(rest.size());
        std::ostringstream os;
        os << "no part scores " << s.min_score << " (best " << std::max(0.0, best) << ")";
        o.reason = os.str();
        out.objects.push_back(o);
        continue;
      }
      const Impl::PartData& part = *impl_->parts[static_cast<size_t>(best_part)];
      o.kind = RecognizedObject::Kind::kPart;
      o.part = part.name;
      o.workbench_from_part = best_pose;
      o.confidence = best;
      std::vector<Eigen::Vector3f> left;
      for (size_t i = 0; i < rest.size(); ++i) {
        if (best_explained[i])
          o.box.extend(rest[i].cast<double>()), ++o.points;
        else
          left.push_back(rest[i]);
      }
      std::ostringstream os;
      os << "the " << part.name << " (score " << best << ")";
      o.reason = os.str();
      out.objects.push_back(o);
      if (++found >= 4 || left.size() == rest.size()) continue;
      for (const std::vector<int>& q :
           registration::EuclideanClusters(left, ours.options().cluster_m, ours.options().min_object_points)) {
        Piece next;
        next.leftover = true;
        for (int i : q) next.points.push_back(left[static_cast<size_t>(i)]);
        queue.push_back(std::move(next));
      }
    }
    out.search_s += Since(t1);
  }
  return out;
}

}  // namespace sar::bench
