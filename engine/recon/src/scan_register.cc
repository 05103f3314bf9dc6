// The scanner's frame registration and the helpers its steps share (scan_steps.h).
#include <algorithm>
#include <cstdio>
#include <numeric>

#include "scan_steps.h"

namespace sar::recon::scan {

registration::IcpOptions ScanIcp(double reach) {
  registration::IcpOptions o;
  o.max_distance_m = reach;
  o.max_iterations = 60;
  o.converged_m = 1e-5;
  o.symmetric_points = 1000;
  return o;
}

registration::ModelOptions ScanModelOptions(const ScanOptions& s) {
  registration::ModelOptions m;
  m.grid_voxel_m = s.model_voxel_m;
  m.grid_margin_m = 0.025;
  return m;
}

registration::AlignOptions ScanAccept(const ScanOptions& s) {
  registration::AlignOptions accept;
  accept.min_inlier_fraction = s.min_inlier_fraction;
  accept.max_rmse_m = s.max_rmse_m;
  return accept;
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
    keep = registration::VoxelSubsampleIndices(points, voxel);
    if (static_cast<int>(keep.size()) <= target * 1.2) break;
  }
  return keep;
}

double MeanDisplacement(const Pose& a, const Pose& b, const std::vector<Eigen::Vector3f>& pts) {
  if (pts.empty()) return 0;
  double s = 0;
  size_t n = 0;
  for (size_t i = 0; i < pts.size(); i += 7, ++n)
    s += ((a * pts[i].cast<double>()) - (b * pts[i].cast<double>())).norm();
  return s / static_cast<double>(n);
}

FrameFit RegisterFrame(const registration::Cloud& view_in_depth,
                       const registration::Model& model,
                       const std::function<const registration::Model&()>& model_with_features,
                       const Pose& predicted,
                       const BenchPlane& bench,
                       const std::vector<Eigen::Vector3f>& part_points,
                       const ScanOptions& o) {
  const registration::AlignOptions accept = ScanAccept(o);
  registration::IcpOptions coarse = ScanIcp(0.015), fine = ScanIcp();
  coarse.planar = fine.planar = true;
  coarse.min_eigen_ratio = fine.min_eigen_ratio = o.min_eigen_ratio;
  auto plausible = [&](const Pose& object_from_depth) {
    const Pose step = predicted.Inverse() * object_from_depth;
    return step.AngleRad() * 180 / M_PI <= o.max_step_deg && step.translation().norm() <= o.max_step_m;
  };
  // The model (object frame) registered to the view (depth frame): depth_from_object.
  const Pose start = OntoBench(predicted, bench, part_points);
  registration::AlignReport rep = registration::RefineIcp(model, view_in_depth, start.Inverse(), coarse, accept);
  rep = registration::RefineIcp(model, view_in_depth, rep.target_from_model, fine, accept);
  FrameFit fit;
  fit.method = "icp";
  if (!rep.success || !plausible(rep.target_from_model.Inverse())) {
    // Large motion (or a wrong fit): the feature-based search against the model so far. A global
    // search needs no prediction: its fit to the model, and to the bench, is its test.
    registration::AlignReport g = registration::AlignGlobal(model_with_features(), view_in_depth, accept, fine);
    if (g.success) {
      const double tilt = TiltFromBench(g.target_from_model.Inverse(), bench);
      if (tilt > o.max_tilt_deg) {
        char why[96];
        std::snprintf(why, sizeof why, "its best fit tilts the part %.0f deg off the bench", tilt);
        g.success = false;
        g.reason = why;
      } else {
        const Pose on = OntoBench(g.target_from_model.Inverse(), bench, part_points);
        g = registration::RefineIcp(model, view_in_depth, on.Inverse(), fine, accept);
      }
    }
    if (g.success) {
      rep = g;
      fit.method = "fpfh";
    } else if (rep.success) {
      rep.success = false;
      rep.reason = "ICP moved the sensor implausibly far, and the feature search found no fit (" + g.reason + ")";
    } else {
      rep.reason = "ICP: " + rep.reason + "; feature search: " + g.reason;
    }
  }
  fit.success = rep.success;
  fit.inlier_fraction = rep.inlier_fraction;
  fit.rmse_m = rep.rmse_m;
  fit.reason = rep.reason;
  if (fit.success) fit.object_from_depth = rep.target_from_model.Inverse();
  return fit;
}

namespace {

// The height of the lowest points of `points` (frame B) in frame A (z up from A's bench): the
// 0.5 % quantile, so that a few stray readings do not decide it.
double LowHeight(const std::vector<Eigen::Vector3f>& points, const Pose& a_from_b) {
  std::vector<double> z;
  z.reserve(points.size());
  for (const auto& p : points) z.push_back((a_from_b * p.cast<double>()).z());
  const auto at = z.begin() + static_cast<std::ptrdiff_t>(z.size() / 200);
  std::nth_element(z.begin(), at, z.end());
  return *at;
}

}  // namespace

std::vector<PassFit> RegisterPass(const SurfacePoints& first, const SurfacePoints& later, const ScanOptions& o) {
  PassFit failed;
  if (first.points.size() < 100 || later.points.size() < 100) {
    failed.reason = "too little surface fused (" + std::to_string(first.points.size()) + " and " +
                    std::to_string(later.points.size()) + " points)";
    return {failed};
  }
  const auto model = registration::Model::FromPoints(first.points, first.normals, ScanModelOptions(o), true);
  registration::Cloud scene;  // no viewpoint: a fused surface is seen from every side
  for (int i : Subsample(later.points, 4 * o.registration_points)) {
    scene.points.push_back(later.points[i]);
    scene.normals.push_back(later.normals[i]);
  }
  scene.valid_in_region = static_cast<int>(scene.points.size());
  registration::AlignOptions accept = ScanAccept(o);
  accept.min_inlier_fraction = o.pass_min_overlap;
  registration::IcpOptions icp = ScanIcp();
  icp.symmetric_weight = 0;
  // The model is the first pass (its frame), the scene the later one: target_from_model is
  // later_from_first.
  const registration::AlignReport g = registration::AlignGlobal(*model, scene, accept, icp);
  if (!g.success) {
    failed.reason = g.reason;
    return {failed};
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // the later surface's centre, first pass's frame
  for (const auto& p : scene.points) centre += p.cast<double>();
  centre = g.target_from_model.Inverse() * Eigen::Vector3d(centre / static_cast<double>(scene.points.size()));
  std::vector<PassFit> fits;
  // The centres of the two surfaces' boxes: a start that lays one box over the other, for when
  // the feature search's fit slid along a wall.
  Eigen::AlignedBox3d first_box, later_box;
  for (const auto& p : first.points) first_box.extend(p.cast<double>());
  for (const auto& p : later.points) later_box.extend(p.cast<double>());
  // A fit is kept unless one already kept is within a millimetre and half a degree of it.
  auto add = [&](const registration::AlignReport& r) {
    const Pose f = r.target_from_model.Inverse();
    for (const PassFit& kept : fits) {
      const Pose d = kept.first_from_pass.Inverse() * f;
      if (d.translation().norm() < 0.001 && Eigen::AngleAxisd(d.rotation()).angle() < 0.0087) return;
    }
    PassFit fit;
    fit.success = true;
    fit.first_from_pass = f;
    fit.overlap = r.inlier_fraction;
    fit.rmse_m = r.rmse_m;
    fits.push_back(fit);
  };
  for (int k = 0; k < 16; ++k) {
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(Eigen::AngleAxisd((k % 4) * M_PI / 2, Eigen::Vector3d::UnitZ())) *
        Eigen::Quaterniond(Eigen::AngleAxisd(k % 8 < 4 ? 0.0 : M_PI, Eigen::Vector3d::UnitX()));
    const Pose turn = Pose(Eigen::Quaterniond::Identity(), centre) * Pose(q, Eigen::Vector3d::Zero()) *
                      Pose(Eigen::Quaterniond::Identity(), -centre);
    Pose first_from_later = turn * g.target_from_model.Inverse();
    if (k >= 8) {
      first_from_later =
          Pose(first_from_later.rotation(), first_box.center() - first_from_later.rotation() * later_box.center());
    }
    registration::AlignReport r =
        registration::RefineIcp(*model, scene, first_from_later.Inverse(), ScanIcp(0.015), accept);
    r = registration::RefineIcp(*model, scene, r.target_from_model, icp, accept);
    if (!r.success) continue;
    add(r);
    // The part stood on the bench in each pass: where the overlap leaves the fit free to slide
    // (a tray's walls say nothing of its height), it rests the later surface on the first's bench,
    // and the first's on the later's; ICP then keeps the height and tilt (planar).
    const Pose fit = r.target_from_model.Inverse();
    for (const bool on_first : {true, false}) {
      const double low = on_first ? LowHeight(later.points, fit) : LowHeight(first.points, fit.Inverse());
      const Eigen::Vector3d up =
          on_first ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d(fit.rotation() * Eigen::Vector3d::UnitZ());
      if (std::abs(low) < 0.001) continue;
      const Pose rested = Pose(Eigen::Quaterniond::Identity(), (on_first ? -low : low) * up) * fit;
      registration::IcpOptions keep = icp;
      keep.planar = true;
      const registration::AlignReport k2 = registration::RefineIcp(*model, scene, rested.Inverse(), keep, accept);
      if (k2.success) add(k2);
    }
  }
  if (fits.empty()) {
    failed.reason = "the feature search's fit did not hold under ICP";
    return {failed};
  }
  std::sort(fits.begin(), fits.end(), [](const PassFit& a, const PassFit& b) { return a.overlap > b.overlap; });
  return fits;
}

}  // namespace sar::recon::scan
