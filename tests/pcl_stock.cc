// PCL's stock pipeline, for the side-by-side benchmark: the PCL alignment tutorial's
// SampleConsensusPrerejective on FPFH of every point, then pcl::IterativeClosestPoint.
#include "pcl_stock.h"

#include <pcl/features/fpfh_omp.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/sample_consensus_prerejective.h>

#include <chrono>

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

pcl::PointCloud<pcl::FPFHSignature33>::Ptr Fpfh(const pcl::PointCloud<pcl::PointNormal>::Ptr& c) {
  pcl::FPFHEstimationOMP<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> f;
  f.setNumberOfThreads(2);
  f.setRadiusSearch(0.025);  // the tutorial's feature radius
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

AlignReport AlignPclStock(const Model& model, const Cloud& scene, const AlignOptions& accept) {
  const double t0 = Now();
  AlignReport r;
  auto source = ToPcl(model.points(), model.normals());
  auto target = ToPcl(scene.points, scene.normals);
  auto fs = Fpfh(source), ft = Fpfh(target);
  pcl::SampleConsensusPrerejective<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> align;
  align.setInputSource(source);
  align.setSourceFeatures(fs);
  align.setInputTarget(target);
  align.setTargetFeatures(ft);
  align.setMaximumIterations(50000);
  align.setNumberOfSamples(3);
  align.setCorrespondenceRandomness(5);
  align.setSimilarityThreshold(0.9f);
  align.setMaxCorrespondenceDistance(2.5f * 0.005f);
  align.setInlierFraction(0.25f);
  pcl::PointCloud<pcl::PointNormal> aligned;
  align.align(aligned);
  if (!align.hasConverged()) {
    r.outcome = registration::AlignOutcome::kNoMatches;
    r.reason = "SampleConsensusPrerejective did not converge";
    r.seconds = Now() - t0;
    return r;
  }
  // ICP scene -> model: every scene point has a model point, not the other way round (the
  // model has sides the sensor does not see).
  pcl::IterativeClosestPoint<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(target);
  icp.setInputTarget(source);
  icp.setMaxCorrespondenceDistance(0.01);
  icp.setMaximumIterations(50);
  icp.setTransformationEpsilon(1e-8);
  icp.setEuclideanFitnessEpsilon(1e-8);
  const Eigen::Matrix4f guess = align.getFinalTransformation().inverse();
  icp.align(aligned, guess);
  ScoreAndAccept(model, scene, icp.getFinalTransformation().inverse(), accept, &r);
  r.iterations = 50000;
  r.seconds = Now() - t0;
  return r;
}

AlignReport RefinePclIcp(
    const Model& model, const Cloud& scene, const Pose& initial, const IcpOptions& o, const AlignOptions& accept) {
  const double t0 = Now();
  AlignReport r;
  // Scene -> model, as ours (the other direction fails: the model has sides the sensor does not see).
  auto model_cloud = ToPcl(model.points(), model.normals());
  auto scene_cloud = ToPcl(scene.points, {});
  pcl::IterativeClosestPoint<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(scene_cloud);
  icp.setInputTarget(model_cloud);
  icp.setMaxCorrespondenceDistance(o.max_distance_m);
  icp.setMaximumIterations(o.max_iterations);
  icp.setTransformationEpsilon(1e-10);
  pcl::PointCloud<pcl::PointNormal> aligned;
  icp.align(aligned, initial.Inverse().Matrix().cast<float>());
  ScoreAndAccept(model, scene, icp.getFinalTransformation().inverse(), accept, &r);
  r.iterations = o.max_iterations;
  r.seconds = Now() - t0;
  return r;
}

}  // namespace sar::bench
