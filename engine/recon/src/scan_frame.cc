// The scan's stated frame (docs/scanning.md, "The scan frame"): z along the support's normal, the
// origin on the support at the centroid of the part's shadow from above, x along the shadow's
// long axis, its sign by the shadow's skew.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "sar/recon/scanner.h"

namespace sar::recon {

namespace {

constexpr double kMinElongation = 0.02;  // (l1 - l2) / (l1 + l2) of the shadow's second moments
constexpr double kMinSkew = 0.05;        // of the third moment along an axis, over sigma^3
constexpr double kMinOffset = 0.02;      // of the volume's centroid off the shadow's, over sigma

}  // namespace

StatedFrame FindStatedFrame(const MeshPrimitive& mesh, double cell_m) {
  StatedFrame out;
  if (mesh.indices.empty()) return out;
  // 1. The shadow: cells whose centre lies inside a triangle projected onto z = 0.
  Eigen::AlignedBox2d box;
  for (const Eigen::Vector3f& p : mesh.positions) box.extend(p.head<2>().cast<double>());
  const int w = static_cast<int>(std::ceil(box.sizes().x() / cell_m)) + 1;
  const int h = static_cast<int>(std::ceil(box.sizes().y() / cell_m)) + 1;
  // Per cell: 0 outside the shadow, else the part's height there (the highest triangle over it).
  std::vector<float> top(static_cast<size_t>(w) * h, 0.0f);
  auto cell = [&](const Eigen::Vector3f& p) {
    return Eigen::Vector2d((p.head<2>().cast<double>() - box.min()) / cell_m);
  };
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const Eigen::Vector3f& pa = mesh.positions[mesh.indices[t]];
    const Eigen::Vector3f& pb = mesh.positions[mesh.indices[t + 1]];
    const Eigen::Vector3f& pc = mesh.positions[mesh.indices[t + 2]];
    const Eigen::Vector2d a = cell(pa), b = cell(pb), c = cell(pc);
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(area) < 1e-12) continue;  // seen edge on from above
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d q(x + 0.5, y + 0.5);
        auto edge = [&](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
          return ((v - u).x() * (q - u).y() - (v - u).y() * (q - u).x()) / area;
        };
        const double wa = edge(b, c), wb = edge(c, a), wc = edge(a, b);  // barycentric
        if (wa < 0 || wb < 0 || wc < 0) continue;
        const float z = std::max(1e-6f, static_cast<float>(wa * pa.z() + wb * pb.z() + wc * pc.z()));
        float& t_ = top[static_cast<size_t>(y) * w + x];
        t_ = std::max(t_, z);
      }
    }
  }
  // 2. Its centroid and second moments.
  std::vector<Eigen::Vector2d> cells;
  std::vector<double> height;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float z = top[static_cast<size_t>(y) * w + x];
      if (z <= 0) continue;
      cells.push_back(box.min() + cell_m * Eigen::Vector2d(x + 0.5, y + 0.5));
      height.push_back(z);
    }
  }
  if (cells.empty()) return out;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero(), heavy = Eigen::Vector2d::Zero();
  double volume = 0;
  for (size_t i = 0; i < cells.size(); ++i) centre += cells[i], heavy += height[i] * cells[i], volume += height[i];
  centre /= static_cast<double>(cells.size());
  heavy /= volume;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : cells) cov += (p - centre) * (p - centre).transpose();
  cov /= static_cast<double>(cells.size());
  out.area_m2 = static_cast<double>(cells.size()) * cell_m * cell_m;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);  // ascending
  const double l1 = eig.eigenvalues()(1), l2 = eig.eigenvalues()(0);
  Eigen::Vector2d x = eig.eigenvectors().col(1);
  if ((l1 - l2) / std::max(l1 + l2, 1e-18) < kMinElongation) {
    x = Eigen::Vector2d::UnitX();
    out.ambiguous = "the part's shadow has no long axis: x is the scan's first view's";
  }
  // 3. The sign, by the first of these that is large enough: where the part's bulk lies (the
  //    centroid of the volume under its top, off the shadow's centroid along x), the shadow's
  //    skew along x (its third moment: the longer tail), the same two along y = z x x; else the
  //    first view's.
  auto sigma = [&](const Eigen::Vector2d& axis) { return std::sqrt(std::max(axis.dot(cov * axis), 1e-18)); };
  auto skew = [&](const Eigen::Vector2d& axis) {
    double m3 = 0;
    for (const auto& p : cells) m3 += std::pow((p - centre).dot(axis), 3);
    return m3 / static_cast<double>(cells.size()) / std::pow(sigma(axis), 3);
  };
  const Eigen::Vector2d y(-x.y(), x.x());
  const double tests[4] = {(heavy - centre).dot(x) / sigma(x), skew(x), (heavy - centre).dot(y) / sigma(y), skew(y)};
  const double needed[4] = {kMinOffset, kMinSkew, kMinOffset, kMinSkew};
  int decided = -1;
  for (int i = 0; i < 4 && decided < 0; ++i) {
    if (std::abs(tests[i]) >= needed[i]) decided = i;
  }
  if (decided >= 0) {
    if (tests[decided] < 0) x = -x;  // along y: turning x round turns y round too
  } else {
    if (x.x() < 0) x = -x;
    if (out.ambiguous.empty())
      out.ambiguous = "the part is symmetric from above: the sign of x is the scan's first view's";
  }
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  r.col(0) << x.x(), x.y(), 0;
  r.col(1) << -x.y(), x.x(), 0;
  out.mesh_from_stated = Pose(r, Eigen::Vector3d(centre.x(), centre.y(), 0));
  return out;
}

}  // namespace sar::recon
