// The registration solvers on synthetic clouds (no renderer): how each one ends, and the
// hand-written ICP Jacobians against central differences. The solvers' accuracy on the twin is
// measured in tracking_test and scanner_test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>

#include "internal.h"
#include "sar/assets/primitives.h"
#include "sar/registration/align.h"

namespace sar::registration {
namespace {

// A 10 x 6 x 4 cm box standing on z = 0, and a cloud of its model's points under `target_from_model`.
std::shared_ptr<const Model> BoxModel() {
  const Mesh box =
      MakeMesh({Transformed(MakeBox({0.1f, 0.06f, 0.04f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.02f)))});
  return Model::Prepare(box, 1.0, {});
}

Cloud CloudOf(const Model& model, const Pose& target_from_model, double noise_m, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0, static_cast<float>(noise_m));
  Cloud c;
  for (const auto& p : model.points()) {
    const Eigen::Vector3d q = target_from_model * p.cast<double>();
    c.points.push_back(q.cast<float>() + Eigen::Vector3f(n(rng), n(rng), n(rng)));
  }
  return c;
}

TEST(AlignReport, SaysHowEachSolverEnded) {
  const auto model = BoxModel();
  const Pose truth = Pose::FromEulerXyz(0, 0, 0.3, {0.05, 0.2, 0});
  const Pose nudged = truth * Pose::FromEulerXyz(0, 0, 0.02, {0.003, -0.002, 0});
  const Cloud cloud = CloudOf(*model, truth, 0.0005, 1);
  IcpOptions icp;
  icp.symmetric_weight = 0;
  const AlignOptions accept;

  // From near the truth: converged and accepted, at the truth.
  const AlignReport ok = RefineIcp(*model, cloud, nudged, icp, accept);
  EXPECT_TRUE(ok.success) << ok.reason;
  EXPECT_EQ(ok.outcome, AlignOutcome::kAccepted);
  EXPECT_EQ(ok.icp_stop, IcpStop::kConverged);
  EXPECT_LT((ok.target_from_model.translation() - truth.translation()).norm(), 0.0005);

  // One iteration: stopped by the limit (and still a report, not an exception).
  IcpOptions one = icp;
  one.max_iterations = 1;
  EXPECT_EQ(RefineIcp(*model, cloud, nudged, one, accept).icp_stop, IcpStop::kIterationLimit);

  // Nothing to register.
  const AlignReport empty = RefineIcp(*model, Cloud{}, nudged, icp, accept);
  EXPECT_FALSE(empty.success);
  EXPECT_EQ(empty.outcome, AlignOutcome::kNoPoints);
  EXPECT_EQ(empty.icp_stop, IcpStop::kNotRun);

  // The cloud half a metre from the prior: no pairs within reach, nothing explained.
  const AlignReport far =
      RefineIcp(*model,
                CloudOf(*model, Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.5, 0, 0)) * truth, 0, 2),
                nudged,
                icp,
                accept);
  EXPECT_EQ(far.icp_stop, IcpStop::kTooFewCorrespondences);
  EXPECT_EQ(far.outcome, AlignOutcome::kTooFewInliers);
  EXPECT_NE(far.reason.find("too few inliers"), std::string::npos) << far.reason;

  // Noisier than the threshold allows.
  AlignOptions strict = accept;
  strict.max_rmse_m = 0.0001;
  const AlignReport noisy = RefineIcp(*model, CloudOf(*model, truth, 0.002, 3), nudged, icp, strict);
  EXPECT_EQ(noisy.outcome, AlignOutcome::kRmseTooHigh);
  EXPECT_NE(noisy.reason.find("RMSE too high"), std::string::npos) << noisy.reason;

  // A search needs points with normals.
  Cloud few;
  few.points.assign(cloud.points.begin(), cloud.points.begin() + 10);
  EXPECT_EQ(AlignGlobal(*model, few, accept, icp).outcome, AlignOutcome::kNoPoints);
  EXPECT_EQ(AlignGlobal(*model, cloud, accept, icp).outcome, AlignOutcome::kNoPoints);  // no normals

  // A rule that vetoes every pose.
  Cloud with_normals = cloud;
  EstimateNormals(&with_normals, 0.01, Eigen::Vector3f(0, 0.2f, 1.0f));
  const AlignReport vetoed = AlignGlobal(*model, with_normals, accept, icp, [](const Pose&) { return false; });
  EXPECT_FALSE(vetoed.success);
  EXPECT_TRUE(vetoed.outcome == AlignOutcome::kInadmissible || vetoed.outcome == AlignOutcome::kNoMatches)
      << ToString(vetoed.outcome);
  EXPECT_STREQ(ToString(AlignOutcome::kAccepted), "accepted");
  EXPECT_STREQ(ToString(IcpStop::kConverged), "converged");
}

// The ICP's hand-written Jacobians against central differences of the residuals they belong to.
Eigen::Vector3d Moved(const Eigen::Vector3d& q, const Vector6d& delta) {
  const Eigen::Vector3d w = delta.head<3>();
  const Eigen::Matrix3d r =
      w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
  return r * q + delta.tail<3>();
}

// "Visible from above" is above in the part's pose on the bench: the same box, with the model's
// +y up (a mesh drawn y-up), keeps its y = +3 cm face and drops the y = -3 cm one, which lies on
// the bench, but for a rim along its edges.
// A hand over the part and an object elsewhere on the bench: with occluder_gap_m and
// score_margin_m they count neither for nor against the fit; without, against it.
TEST(Icp, APlanarUpdateTurnsOnlyAboutTheModelsZAndMovesOnlyAlongItsFloor) {
  const auto model = BoxModel();
  const Pose truth = Pose::FromEulerXyz(0.4, -0.2, 0.3, {0.05, 0.2, 0.6});
  const Cloud cloud = CloudOf(*model, truth, 0.0003, 2);
  IcpOptions icp;
  icp.planar = true;
  const AlignOptions accept;
  // Off by a turn about the model's z and a slide along its floor: found.
  const Pose slid = truth * Pose::FromEulerXyz(0, 0, 0.05, {0.003, -0.002, 0});
  const AlignReport found = RefineIcp(*model, cloud, slid, icp, accept);
  EXPECT_TRUE(found.success) << found.reason;
  EXPECT_LT((found.target_from_model.translation() - truth.translation()).norm(), 0.0003);
  EXPECT_LT((truth.Inverse() * found.target_from_model).AngleRad(), 0.002);
  // Tilted and raised as well: the tilt and the height stay as they started (the model's z axis
  // and its origin's height along it), the rest is still found.
  const Pose tilted = truth * Pose::FromEulerXyz(0.03, 0, 0.05, {0.003, -0.002, 0.002});
  const Pose kept = RefineIcp(*model, cloud, tilted, icp, accept).target_from_model;
  const Eigen::Vector3d up = tilted.rotation() * Eigen::Vector3d::UnitZ();
  EXPECT_LT((kept.rotation() * Eigen::Vector3d::UnitZ() - up).norm(), 1e-9);
  EXPECT_NEAR(up.dot(kept.translation()), up.dot(tilted.translation()), 1e-9);
}

TEST(Icp, ADirectionThePairsDoNotConstrainKeepsTheStartsValue) {
  // A cylinder turned about its own axis looks the same: with min_eigen_ratio the turn stays
  // where it started, and the slide, which the wall constrains, is still found.
  const Mesh can =
      MakeMesh({Transformed(MakeCylinder(0.03f, 0.08f, 96), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.04f)))});
  const auto model = Model::Prepare(can, 1.0, {});
  const Pose truth = Pose::FromEulerXyz(0.3, 0.1, 0, {0.02, 0.1, 0.5});
  const Cloud cloud = CloudOf(*model, truth, 0.0003, 3);
  IcpOptions icp;
  icp.planar = true;
  icp.symmetric_weight = 0;
  icp.min_eigen_ratio = 0.05;
  const Pose start = truth * Pose::FromEulerXyz(0, 0, 0.2, {0.002, 0.001, 0});
  const Pose held = RefineIcp(*model, cloud, start, icp, AlignOptions()).target_from_model;
  const Pose turn = start.Inverse() * held;  // in the model frame
  EXPECT_LT(turn.AngleRad(), 1e-4);
  const Eigen::Vector3d axis = truth * Eigen::Vector3d(0, 0, 0.04);
  EXPECT_LT((held * Eigen::Vector3d(0, 0, 0.04) - axis).norm(), 0.0003);
}

TEST(AlignReport, LeavesOutReadingsInFrontOfThePartAndAwayFromIt) {
  const auto model = BoxModel();
  const Pose truth = Pose::FromEulerXyz(0, 0, 0.3, {0.05, 0.2, 0});
  Cloud cloud = CloudOf(*model, truth, 0.0003, 4);
  cloud.viewpoint = Eigen::Vector3f(0.05f, 0.75f, 1.0f);  // the sensor, above and behind
  const size_t part = cloud.points.size();
  // A hand: a 6 x 4 cm sheet of readings 1.5 cm in front of the box's top, on the rays to it.
  const Eigen::Vector3f top = (truth * Eigen::Vector3d(0, 0, 0.04)).cast<float>();
  size_t hand = 0;
  for (float x = -0.03f; x <= 0.03f; x += 0.004f) {
    for (float y = -0.02f; y <= 0.02f; y += 0.004f, ++hand) {
      const Eigen::Vector3f on_top = top + Eigen::Vector3f(x, y, 0);
      cloud.points.push_back(on_top + 0.015f * (cloud.viewpoint - on_top).normalized());
    }
  }
  // Something else on the bench, 20 cm away.
  size_t other = 0;
  for (float x = 0; x < 0.04f; x += 0.004f)
    for (float y = 0; y < 0.04f; y += 0.004f, ++other) cloud.points.emplace_back(-0.2f + x, 0.1f + y, 0.02f);
  IcpOptions icp;  // as a tracking update: correspondences within 1 cm
  icp.symmetric_weight = 0;
  icp.max_distance_m = 0.01;
  AlignOptions accept;
  const AlignReport all = RefineIcp(*model, cloud, truth, icp, accept);
  EXPECT_NEAR(all.inlier_fraction, static_cast<double>(part) / cloud.points.size(), 0.03);
  EXPECT_EQ(all.occluder_fraction, 0);
  EXPECT_EQ(all.scored_points, static_cast<int>(cloud.points.size()));
  accept.occluder_gap_m = 0.01;
  accept.score_margin_m = 0.02;
  const AlignReport aside = RefineIcp(*model, cloud, truth, icp, accept);
  EXPECT_TRUE(aside.success) << aside.reason;
  EXPECT_GT(aside.inlier_fraction, 0.97);
  EXPECT_NEAR(aside.occluder_fraction, static_cast<double>(hand) / cloud.points.size(), 0.02);
  EXPECT_NEAR(aside.outside_fraction, static_cast<double>(other) / cloud.points.size(), 0.005);
  EXPECT_NEAR(aside.scored_points, static_cast<int>(part), 0.03 * part);
  // Readings just over the surface (a finger resting on the part, under the 1 cm gap) still
  // count against it.
  Cloud touching = CloudOf(*model, truth, 0.0003, 5);
  touching.viewpoint = cloud.viewpoint;
  const size_t n = touching.points.size();
  for (size_t i = 0; i < n; i += 2) touching.points[i] += 0.006f * (cloud.viewpoint - touching.points[i]).normalized();
  IcpOptions once = icp;
  once.max_iterations = 1;
  const AlignReport close = RefineIcp(*model, touching, truth, once, accept);
  EXPECT_LT(close.occluder_fraction, 0.02);
}

TEST(Model, KeepsTheFacesSeenFromItsUpDirection) {
  const Mesh box =
      MakeMesh({Transformed(MakeBox({0.1f, 0.06f, 0.04f}), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.02f)))});
  auto on_face = [](const Model& m, int axis, float at) {
    int n = 0;
    for (const auto& p : m.points()) n += std::abs(p[axis] - at) < 1e-4f;
    return n;
  };
  const auto z_up = Model::Prepare(box, 1.0, {});
  // (Points within the visibility test's 1.5 mm tolerance of an edge count as seen.)
  EXPECT_GT(on_face(*z_up, 2, 0.04f), 300);                          // the top
  EXPECT_LT(on_face(*z_up, 2, 0.0f), on_face(*z_up, 2, 0.04f) / 5);  // the face on the bench
  ModelOptions o;
  o.up_in_model = Eigen::Vector3d(0, 2, 0);  // normalised
  const auto y_up = Model::Prepare(box, 1.0, o);
  EXPECT_GT(on_face(*y_up, 1, 0.03f), 300);
  EXPECT_LT(on_face(*y_up, 1, -0.03f), on_face(*y_up, 1, 0.03f) / 5);
  EXPECT_GT(on_face(*y_up, 2, 0.0f), 100);  // now a side
  o.up_in_model = Eigen::Vector3d::Zero();
  EXPECT_THROW(Model::Prepare(box, 1.0, o), std::exception);
}

TEST(Model, AWholeThinPlatesFeaturesAreThoseOfTheFaceASensorSees) {
  // A 4 mm plate, its whole surface: a sensor above sees its top and the edges, never the face
  // underneath, 4 mm away, well inside the features' 25 mm radius.
  const Mesh plate = MakeMesh({MakeBox({0.06f, 0.04f, 0.004f})});
  ModelOptions o;
  o.visible_only = false;
  o.iss_keypoints = false;
  const auto m = Model::Prepare(plate, 1.0, o);
  const Model::Impl& im = m->impl();
  // What the sensor sees: every point but those of the face underneath.
  std::vector<Eigen::Vector3f> seen, seen_n;
  std::vector<int> index_in_seen(im.points.size(), -1);
  for (size_t i = 0; i < im.points.size(); ++i) {
    if (im.normals[i].z() < -0.5f) continue;
    index_in_seen[i] = static_cast<int>(seen.size());
    seen.push_back(im.points[i]), seen_n.push_back(im.normals[i]);
  }
  auto distance = [](const Feature& a, const Feature& b) {
    double d = 0;
    for (size_t i = 0; i < a.size(); ++i) d += (a[i] - b[i]) * (a[i] - b[i]);
    return std::sqrt(d);
  };
  // The top's keypoints: their features in the model, over what the sensor sees, over both faces.
  std::vector<size_t> top;
  std::vector<int> in_seen, in_model;
  for (size_t k = 0; k < im.keypoints.size(); ++k) {
    const size_t i = static_cast<size_t>(im.keypoints[k]);
    if (im.normals[i].z() < 0.9f) continue;
    top.push_back(k), in_seen.push_back(index_in_seen[i]), in_model.push_back(static_cast<int>(i));
  }
  const std::vector<Feature> scene = ComputeFpfh(seen, seen_n, in_seen, im.feature_radius);
  const std::vector<Feature> two = ComputeFpfh(im.points, im.normals, in_model, im.feature_radius);
  double one_sided = 0, both = 0;
  const int n = static_cast<int>(top.size());
  for (size_t j = 0; j < top.size(); ++j) {
    one_sided += distance(im.features[top[j]], scene[j]);
    both += distance(two[j], scene[j]);
  }
  ASSERT_GT(n, 10);
  std::cout << "[ figures  ] FPFH distance to the seen face's, mean over " << n << " keypoints: one-sided "
            << one_sided / n << ", over both faces " << both / n << "\n";
  EXPECT_LT(one_sided / n, 0.2 * both / n);
}

TEST(IcpJacobians, MatchCentralDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  auto vec = [&] { return Eigen::Vector3d(u(rng), u(rng), u(rng) + 0.3); };
  const double h = 1e-6;
  double worst_plane = 0, worst_h = 0, worst_g = 0;
  for (int trial = 0; trial < 20; ++trial) {
    // Point to plane: r(delta) = n . (moved q - p).
    const Eigen::Vector3d q = vec(), p = vec(), n = vec().normalized();
    const Vector6d j = PointToPlaneJacobian(q, n);
    for (int k = 0; k < 6; ++k) {
      Vector6d d = Vector6d::Zero();
      d[k] = h;
      const double numeric = (n.dot(Moved(q, d) - p) - n.dot(Moved(q, -d) - p)) / (2 * h);
      worst_plane = std::max(worst_plane, std::abs(numeric - j[k]));
    }
    // Symmetric term: e(delta) = moved q - p; its closed-form H and g against sum J'J and J'e with
    // J from central differences.
    SymmetricSums sums;
    Matrix6d h_numeric = Matrix6d::Zero();
    Vector6d g_numeric = Vector6d::Zero();
    for (int pair = 0; pair < 7; ++pair) {
      const Eigen::Vector3d qi = vec(), pi = vec();
      sums.Add(qi, qi - pi);
      Eigen::Matrix<double, 3, 6> jn;
      for (int k = 0; k < 6; ++k) {
        Vector6d d = Vector6d::Zero();
        d[k] = h;
        jn.col(k) = (Moved(qi, d) - Moved(qi, -d)) / (2 * h);
      }
      h_numeric += jn.transpose() * jn;
      g_numeric += jn.transpose() * (qi - pi);
    }
    EXPECT_EQ(sums.pairs(), 7);
    worst_h = std::max(worst_h, (sums.H() - h_numeric).cwiseAbs().maxCoeff());
    worst_g = std::max(worst_g, (sums.g() - g_numeric).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst_plane, 1e-8);
  EXPECT_LT(worst_h, 1e-7);
  EXPECT_LT(worst_g, 1e-7);
  std::cout << "[ figures  ] ICP Jacobians vs central differences: point to plane " << worst_plane << ", symmetric H "
            << worst_h << ", g " << worst_g << "\n";
}

}  // namespace
}  // namespace sar::registration
