// PCL's pipelines, for the side-by-side benchmark (pcl_stock.h): the PCL alignment tutorial's
// VoxelGrid + FPFH + SampleConsensusPrerejective + ICP, and point-to-plane ICP for tracking.
#include "pcl_stock.h"

#include <pcl/features/fpfh_omp.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/keypoints/sift_keypoint.h>
#include <pcl/registration/ia_ransac.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/sample_consensus_prerejective.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <tuple>

namespace sar::bench {
using namespace registration;
namespace {

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

pcl::PointCloud<pcl::PointNormal>::Ptr ToPcl(const std::vector<Eigen::Vector3f>& p,
                                             const std::vector<Eigen::Vector3f>& n) {
  pcl::PointCloud<pcl::PointNormal>::Ptr c(new pcl::PointCloud<pcl::PointNormal>);
  c->resize(p.size());
  for (size_t i = 0; i < p.size(); ++i) {
    auto& q = (*c)[i];
    q.x = p[i].x(), q.y = p[i].y(), q.z = p[i].z();
    if (i < n.size()) q.normal_x = n[i].x(), q.normal_y = n[i].y(), q.normal_z = n[i].z();
  }
  return c;
}

pcl::PointCloud<pcl::FPFHSignature33>::Ptr Fpfh(const pcl::PointCloud<pcl::PointNormal>::Ptr& c, double radius_m) {
  pcl::FPFHEstimationOMP<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> f;
  f.setNumberOfThreads(2);
  f.setRadiusSearch(radius_m);
  f.setInputCloud(c);
  f.setInputNormals(c);
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr out(new pcl::PointCloud<pcl::FPFHSignature33>);
  f.compute(*out);
  return out;
}

void ScoreAndAccept(
    const Model& model, const Cloud& scene, const Eigen::Matrix4f& m, const AlignOptions& a, AlignReport* r) {
  // The same measure as ours, so the comparison is fair.
  const Pose x = Pose::FromMatrix(m.cast<double>());
  AlignReport s = RefineIcp(model, scene, x, IcpOptions{true, 1e-9, 1, 1.0, a.inlier_distance_m}, a);
  r->target_from_model = x;
  r->inlier_fraction = s.inlier_fraction;
  r->rmse_m = s.rmse_m;
  r->success = s.success;
  r->outcome = s.outcome;
  r->icp_stop = s.icp_stop;
  r->reason = s.reason;
}

}  // namespace

struct PclModel {
  PclSearchSettings settings;
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud;  ///< downsampled, with the model's normals
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr features;
  pcl::PointCloud<pcl::PointNormal>::Ptr full;                                    ///< every model point: the ICP target
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;  ///< tracking
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> polish;  ///< after a search
  double extent_m = 0.2;
  // The seed's pipeline: SIFT keypoints on curvature, FPFH there.
  pcl::PointCloud<pcl::PointNormal>::Ptr sift_keys;
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr sift_features;
};

namespace {

// Normals (and curvature, which SIFT on a point cloud without colour runs on) of every point.
void NormalsAndCurvature(const pcl::PointCloud<pcl::PointNormal>::Ptr& c, const Eigen::Vector3f& viewpoint) {
  pcl::NormalEstimationOMP<pcl::PointNormal, pcl::PointNormal> ne;
  ne.setNumberOfThreads(2);
  ne.setRadiusSearch(0.01);
  if (viewpoint.allFinite()) ne.setViewPoint(viewpoint.x(), viewpoint.y(), viewpoint.z());
  ne.setInputCloud(c);
  ne.compute(*c);
}

// SIFT keypoints on curvature (PCL's keypoint tutorial, the scale set to these parts: 5 mm, 3
// octaves of 4 scales, contrast 0.001), as points of `c` with their normals; FPFH (25 mm) there
// over all of `c`.
std::pair<pcl::PointCloud<pcl::PointNormal>::Ptr, pcl::PointCloud<pcl::FPFHSignature33>::Ptr> SiftFpfh(
    const pcl::PointCloud<pcl::PointNormal>::Ptr& c) {
  pcl::SIFTKeypoint<pcl::PointNormal, pcl::PointWithScale> sift;
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree(new pcl::search::KdTree<pcl::PointNormal>);
  sift.setSearchMethod(tree);
  sift.setScales(0.005f, 3, 4);
  sift.setMinimumContrast(0.001f);
  sift.setInputCloud(c);
  pcl::PointCloud<pcl::PointWithScale> found;
  sift.compute(found);
  pcl::PointCloud<pcl::PointNormal>::Ptr keys(new pcl::PointCloud<pcl::PointNormal>);
  tree->setInputCloud(c);
  for (const auto& k : found) {
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    pcl::PointNormal q;
    q.x = k.x, q.y = k.y, q.z = k.z;
    if (tree->nearestKSearch(q, 1, idx, d2) == 1) keys->push_back((*c)[idx[0]]);
  }
  pcl::FPFHEstimationOMP<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> f;
  f.setNumberOfThreads(2);
  f.setRadiusSearch(0.025);
  f.setInputCloud(keys);
  f.setSearchSurface(c);
  f.setInputNormals(c);
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr features(new pcl::PointCloud<pcl::FPFHSignature33>);
  f.compute(*features);
  return {keys, features};
}

}  // namespace

pcl::PointCloud<pcl::PointNormal>::Ptr Downsample(const pcl::PointCloud<pcl::PointNormal>::Ptr& c, double leaf) {
  pcl::VoxelGrid<pcl::PointNormal> grid;
  grid.setLeafSize(static_cast<float>(leaf), static_cast<float>(leaf), static_cast<float>(leaf));
  grid.setInputCloud(c);
  pcl::PointCloud<pcl::PointNormal>::Ptr out(new pcl::PointCloud<pcl::PointNormal>);
  grid.filter(*out);
  return out;
}

std::string PclSearchSettings::Describe() const {
  char b[300];
  std::snprintf(b,
                sizeof b,
                "leaf %.1f mm, normals %.1f mm, FPFH %.1f mm, %d iterations, randomness %d, similarity %.2f, "
                "correspondences %.1f mm, inlier fraction %.2f",
                1000 * leaf_m,
                1000 * normal_radius_m,
                1000 * feature_radius_m,
                iterations,
                randomness,
                similarity,
                1000 * max_correspondence_m,
                inlier_fraction);
  return b;
}

PclSearchSettings PclTutorialSettings() { return {}; }

PclSearchSettings PclTuning::For(double d) const {
  PclSearchSettings s;
  s.leaf_m = leaf_m;
  s.normal_radius_m = normal_leaves * leaf_m;
  s.feature_radius_m = feature_fraction * d;
  s.iterations = iterations;
  s.randomness = randomness;
  s.similarity = similarity;
  s.max_correspondence_m = correspondence_leaves * leaf_m;
  s.inlier_fraction = inlier_fraction;
  return s;
}

std::shared_ptr<PclModel> PreparePclModel(const Model& model, const PclSearchSettings& settings) {
  auto m = std::make_shared<PclModel>();
  m->settings = settings;
  m->full = ToPcl(model.points(), model.normals());
  m->cloud = Downsample(m->full, settings.leaf_m);
  for (auto& p : m->cloud->points) {  // VoxelGrid averages the normals: unit length again
    Eigen::Vector3f n(p.normal_x, p.normal_y, p.normal_z);
    if (n.norm() > 1e-6f) n.normalize();
    p.normal_x = n.x(), p.normal_y = n.y(), p.normal_z = n.z();
  }
  m->features = Fpfh(m->cloud, settings.feature_radius_m);
  m->icp.setInputTarget(m->full);
  // The searches' polish: scene -> model (every scene point has a model point, not the other way
  // round: the model has sides the sensor does not see), point to plane, 1 cm, as ours.
  m->polish.setInputTarget(m->full);
  m->polish.setMaxCorrespondenceDistance(0.01);
  m->polish.setMaximumIterations(50);
  m->polish.setTransformationEpsilon(1e-12);
  m->extent_m = model.bounds().sizes().norm();
  // The seed's: curvature from the model's own points (the mesh's normals kept for ICP).
  pcl::PointCloud<pcl::PointNormal>::Ptr with_curvature(new pcl::PointCloud<pcl::PointNormal>(*m->full));
  NormalsAndCurvature(with_curvature, Eigen::Vector3f::Constant(NAN));
  std::tie(m->sift_keys, m->sift_features) = SiftFpfh(with_curvature);
  return m;
}

namespace {

// A search's result (scene_from_model) polished by the model's point-to-plane ICP, then scored
// and accepted by our measure.
void Polish(PclModel& pm,
            const Model& model,
            const Cloud& scene,
            const Eigen::Matrix4f& scene_from_model,
            const AlignOptions& accept,
            AlignReport* r) {
  pm.polish.setInputSource(ToPcl(scene.points, scene.normals));
  pcl::PointCloud<pcl::PointNormal> aligned;
  pm.polish.align(aligned, scene_from_model.inverse());
  ScoreAndAccept(model, scene, pm.polish.getFinalTransformation().inverse(), accept, r);
}

}  // namespace

size_t SiftKeypointCount(const PclModel& pm) { return pm.sift_keys ? pm.sift_keys->size() : 0; }

// A search that found nothing, after t0.
AlignReport NoMatches(const char* reason, double t0) {
  AlignReport r;
  r.outcome = registration::AlignOutcome::kNoMatches;
  r.reason = reason;
  r.seconds = Now() - t0;
  return r;
}

// How both PCL searches end: unconverged is no matches, else the shared polish and acceptance.
template <class Search>
AlignReport Conclude(Search& search,
                     const char* unconverged,
                     int iterations,
                     PclModel& pm,
                     const Model& model,
                     const Cloud& scene,
                     const AlignOptions& accept,
                     double t0) {
  pcl::PointCloud<pcl::PointNormal> aligned;
  search.align(aligned);
  if (!search.hasConverged()) return NoMatches(unconverged, t0);
  AlignReport r;
  Polish(pm, model, scene, search.getFinalTransformation(), accept, &r);
  r.iterations = iterations;
  r.seconds = Now() - t0;
  return r;
}

AlignReport AlignPclSearch(PclModel& pm, const Model& model, const Cloud& scene, const AlignOptions& accept) {
  const double t0 = Now();
  const PclSearchSettings& st = pm.settings;
  auto target = Downsample(ToPcl(scene.points, scene.normals), st.leaf_m);
  {
    // The tutorial estimates the scene's normals after downsampling (towards the sensor).
    pcl::NormalEstimationOMP<pcl::PointNormal, pcl::PointNormal> ne;
    ne.setNumberOfThreads(2);
    ne.setRadiusSearch(st.normal_radius_m);
    ne.setViewPoint(scene.viewpoint.x(), scene.viewpoint.y(), scene.viewpoint.z());
    ne.setInputCloud(target);
    ne.compute(*target);
  }
  auto ft = Fpfh(target, st.feature_radius_m);
  pcl::SampleConsensusPrerejective<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> align;
  align.setInputSource(pm.cloud);
  align.setSourceFeatures(pm.features);
  align.setInputTarget(target);
  align.setTargetFeatures(ft);
  align.setMaximumIterations(st.iterations);
  align.setNumberOfSamples(3);
  align.setCorrespondenceRandomness(st.randomness);
  align.setSimilarityThreshold(st.similarity);
  align.setMaxCorrespondenceDistance(static_cast<float>(st.max_correspondence_m));
  align.setInlierFraction(st.inlier_fraction);
  return Conclude(align, "SampleConsensusPrerejective did not converge", st.iterations, pm, model, scene, accept, t0);
}

AlignReport AlignSeedPipeline(PclModel& pm, const Model& model, const Cloud& scene, const AlignOptions& accept) {
  const double t0 = Now();
  auto target = ToPcl(scene.points, scene.normals);
  NormalsAndCurvature(target, scene.viewpoint);
  const auto [keys, features] = SiftFpfh(target);
  if (keys->size() < 3 || pm.sift_keys->size() < 3) return NoMatches("too few SIFT keypoints", t0);
  pcl::SampleConsensusInitialAlignment<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> ia;
  ia.setInputSource(pm.sift_keys);
  ia.setSourceFeatures(pm.sift_features);
  ia.setInputTarget(keys);
  ia.setTargetFeatures(features);
  ia.setMinSampleDistance(0.02f);  // samples 2 cm apart (parts of 10-25 cm)
  ia.setMaxCorrespondenceDistance(0.0125);
  ia.setMaximumIterations(1000);  // PCL's default; 5000 found no more (2/9 on 3 poses per part)
  return Conclude(ia, "SAC-IA did not converge", 1000, pm, model, scene, accept, t0);
}

AlignReport RefinePclIcp(PclModel& pm,
                         const Model& model,
                         const Cloud& scene,
                         const Pose& initial,
                         const IcpOptions& o,
                         const AlignOptions& accept) {
  const double t0 = Now();
  AlignReport r;
  // Scene -> model, as ours (the other direction fails: the model has sides the sensor does not
  // see); the target (the model, its k-d tree) was set once, as a tracking loop would.
  auto& icp = pm.icp;
  icp.setInputSource(ToPcl(scene.points, {}));
  icp.setMaxCorrespondenceDistance(o.max_distance_m);
  icp.setMaximumIterations(o.max_iterations);
  // Our rule: stop when an update moves the model less than converged_m; PCL compares the
  // squared translation of an update, and the cosine of its rotation.
  icp.setTransformationEpsilon(o.converged_m * o.converged_m);
  const double angle = o.converged_m / pm.extent_m;
  icp.setTransformationRotationEpsilon(std::cos(angle));
  pcl::PointCloud<pcl::PointNormal> aligned;
  icp.align(aligned, initial.Inverse().Matrix().cast<float>());
  ScoreAndAccept(model, scene, icp.getFinalTransformation().inverse(), accept, &r);
  r.iterations = o.max_iterations;  // at most (PCL keeps the count to itself)
  r.seconds = Now() - t0;
  return r;
}

}  // namespace sar::bench
