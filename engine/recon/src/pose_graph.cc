// The keyframes' pose graph: its edges (consecutive keyframes and loop closures) and its solver.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "scan_steps.h"

namespace sar::recon {
namespace {

// An edge's error under poses xi, xj: the anchor's displacement and the rotation times the lever.
Eigen::Matrix<double, 6, 1> EdgeResidual(const Pose& xi, const Pose& xj, const PoseEdge& edge) {
  const Pose e = edge.i_from_j.Inverse() * (xi.Inverse() * xj);
  const Eigen::AngleAxisd aa(e.rotation());
  Eigen::Matrix<double, 6, 1> r;
  r.head<3>() = e * edge.anchor - edge.anchor;
  r.tail<3>() = edge.lever_m * aa.angle() * aa.axis();
  return r;
}

}  // namespace

std::vector<Pose> OptimizePoseGraph(std::vector<Pose> x, const std::vector<PoseEdge>& edges, int iterations) {
  const int n = static_cast<int>(x.size());
  if (n < 2 || edges.empty()) return x;
  const auto& residual = EdgeResidual;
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

namespace scan {

KeyframeGraph BuildKeyframeGraph(const std::vector<Pose>& nodes,
                                 const std::vector<const KeyCloud*>& clouds,
                                 const ScanOptions& o) {
  KeyframeGraph g;
  // Errors are measured at the part: its centre (a little above the bench origin) in each frame.
  auto anchor = [&](size_t node) -> Eigen::Vector3d { return nodes[node].Inverse() * Eigen::Vector3d(0, 0, 0.03); };
  for (size_t a = 0; a + 1 < nodes.size(); ++a) {
    g.edges.push_back(
        {static_cast<int>(a), static_cast<int>(a + 1), nodes[a].Inverse() * nodes[a + 1], 1.0, anchor(a + 1)});
  }
  const registration::AlignOptions accept = ScanAccept(o);
  for (size_t a = 0; a < nodes.size(); ++a) {
    std::shared_ptr<const registration::Model> model_a;
    for (size_t b = a + 2; b < nodes.size(); ++b) {
      const Eigen::Vector3d za = nodes[a].rotation() * Eigen::Vector3d::UnitZ(),
                            zb = nodes[b].rotation() * Eigen::Vector3d::UnitZ();
      if (std::acos(std::clamp(za.dot(zb), -1.0, 1.0)) * 180 / M_PI > o.loop_max_deg) continue;
      const KeyCloud& ca = *clouds[a];
      const KeyCloud& cb = *clouds[b];
      if (!model_a) model_a = registration::Model::FromPoints(ca.points, ca.normals, ScanModelOptions(o), false);
      registration::Cloud cloud_b;  // keyframe b's depth frame; model a is in a's
      cloud_b.points = cb.points, cloud_b.normals = cb.normals;
      cloud_b.viewpoint = Eigen::Vector3f::Zero();
      cloud_b.valid_in_region = static_cast<int>(cb.points.size());
      const Pose b_from_a_chain = nodes[b].Inverse() * nodes[a];
      registration::AlignReport rep =
          registration::RefineIcp(*model_a, cloud_b, b_from_a_chain, ScanIcp(0.015), accept);
      rep = registration::RefineIcp(*model_a, cloud_b, rep.target_from_model, ScanIcp(), accept);
      if (!rep.success) continue;
      const Pose a_from_b = rep.target_from_model.Inverse();
      if ((b_from_a_chain * a_from_b).translation().norm() > 0.02) continue;  // a wrong fit, not drift
      g.loop_edges.push_back(g.edges.size());
      g.edges.push_back({static_cast<int>(a), static_cast<int>(b), a_from_b, 1.0, anchor(b)});
    }
  }
  return g;
}

namespace {

// The turn by `angle` about the vertical through `centre` (object frame).
Pose TurnAbout(const Eigen::Vector2d& centre, double angle) {
  const Eigen::Vector3d c(centre.x(), centre.y(), 0);
  const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Pose(r, c - r * c);
}

}  // namespace

Turntable FitTurntable(const std::vector<Pose>& x, double max_off_m, double max_tilt_deg) {
  Turntable t;
  if (x.size() < 3) return t;
  // Each view relative to the first: a turn by a_k about the axis moves the sensor by
  // (I - R_k) c in x and y, and not at all in z.
  std::vector<double> angle(x.size());
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * x.size(), 2);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(2 * x.size());
  double lo = 0, hi = 0;
  for (size_t k = 0; k < x.size(); ++k) {
    const Pose d = x[k] * x[0].Inverse();
    const Eigen::Matrix3d r = d.RotationMatrix();
    angle[k] = std::atan2(r(1, 0), r(0, 0));
    if (k > 0) angle[k] = angle[k - 1] + std::remainder(angle[k] - angle[k - 1], 2 * M_PI);  // unwrapped
    lo = std::min(lo, angle[k]), hi = std::max(hi, angle[k]);
    t.worst_tilt_deg = std::max(t.worst_tilt_deg, std::acos(std::clamp(r(2, 2), -1.0, 1.0)) * 180 / M_PI);
    a.block<2, 2>(2 * k, 0) = Eigen::Matrix2d::Identity() - r.topLeftCorner<2, 2>();
    b.segment<2>(2 * k) = d.translation().head<2>();
  }
  if ((hi - lo) * 180 / M_PI < 90) return t;
  t.centre = a.colPivHouseholderQr().solve(b);
  for (size_t k = 0; k < x.size(); ++k) {
    // The sensor's place against the turn's: the views' own poses hold it.
    const Pose turned = TurnAbout(t.centre, angle[k]) * x[0];
    t.worst_m = std::max(t.worst_m, (turned.translation() - x[k].translation()).norm());
  }
  t.found = t.worst_m <= max_off_m && t.worst_tilt_deg <= max_tilt_deg;
  return t;
}

std::vector<Pose> OptimizeTurntableGraph(const std::vector<Pose>& x,
                                         const std::vector<PoseEdge>& edges,
                                         const Turntable& turntable,
                                         int iterations) {
  const int n = static_cast<int>(x.size());
  if (n < 2 || edges.empty()) return x;
  // Unknowns: where the axis meets the bench (x, y), then each node's angle but the first's. (The
  // axis leaning too, two more unknowns, did worse on the shapes bench: docs/scanning.md.)
  Eigen::VectorXd p = Eigen::VectorXd::Zero(n + 1);
  p.head<2>() = turntable.centre;
  for (int k = 1; k < n; ++k) {
    const Eigen::Matrix3d r = (x[k] * x[0].Inverse()).RotationMatrix();
    p[k + 1] = std::atan2(r(1, 0), r(0, 0));
  }
  auto node = [&](const Eigen::VectorXd& q, int k) { return k == 0 ? x[0] : TurnAbout(q.head<2>(), q[k + 1]) * x[0]; };
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd h = Eigen::MatrixXd::Zero(n + 1, n + 1);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(n + 1);
    for (const PoseEdge& e : edges) {
      const Eigen::Matrix<double, 6, 1> r0 = EdgeResidual(node(p, e.i), node(p, e.j), e);
      // The columns this edge depends on: the axis, and its nodes' angles.
      std::vector<int> cols = {0, 1};
      if (e.i > 0) cols.push_back(e.i + 1);
      if (e.j > 0) cols.push_back(e.j + 1);
      Eigen::MatrixXd jac(6, cols.size());
      const double step = 1e-7;
      for (size_t c = 0; c < cols.size(); ++c) {
        Eigen::VectorXd q = p;
        q[cols[c]] += step;
        jac.col(static_cast<Eigen::Index>(c)) = (EdgeResidual(node(q, e.i), node(q, e.j), e) - r0) / step;
      }
      for (size_t c = 0; c < cols.size(); ++c) {
        g[cols[c]] += e.weight * jac.col(static_cast<Eigen::Index>(c)).dot(r0);
        for (size_t d = 0; d < cols.size(); ++d)
          h(cols[c], cols[d]) +=
              e.weight * jac.col(static_cast<Eigen::Index>(c)).dot(jac.col(static_cast<Eigen::Index>(d)));
      }
    }
    h.diagonal().array() += 1e-9;
    const Eigen::VectorXd dp = h.ldlt().solve(-g);
    if (!dp.allFinite()) break;
    p += dp;
    if (dp.cwiseAbs().maxCoeff() < 1e-10) break;
  }
  std::vector<Pose> out(x.size());
  for (int k = 0; k < n; ++k) out[k] = node(p, k);
  return out;
}

double LoopResidual(const KeyframeGraph& g, const std::vector<Pose>& x, const std::vector<const KeyCloud*>& clouds) {
  double s = 0;
  for (size_t e : g.loop_edges) {
    const PoseEdge& pe = g.edges[e];
    s += MeanDisplacement(pe.i_from_j, x[pe.i].Inverse() * x[pe.j], clouds[pe.j]->points);
  }
  return g.loop_edges.empty() ? 0.0 : s / static_cast<double>(g.loop_edges.size());
}

}  // namespace scan
}  // namespace sar::recon
