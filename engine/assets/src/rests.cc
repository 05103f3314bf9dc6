#include "sar/assets/rests.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace sar {

std::vector<BenchRest> BenchRests(const std::vector<Eigen::Vector3f>& points,
                                  const Eigen::Vector3d& centre,
                                  double min_share) {
  if (points.empty()) return {};
  // Directions spread evenly over the sphere (a Fibonacci lattice), and the centre's height over
  // a bench the part lies on with each of them down: the farthest point along it.
  constexpr int kDirections = 3000;
  std::vector<Eigen::Vector3d> dirs(kDirections);
  std::vector<double> height(kDirections, -1e9);
  for (int i = 0; i < kDirections; ++i) {
    const double z = 1 - (2.0 * i + 1) / kDirections, r = std::sqrt(1 - z * z);
    const double a = i * M_PI * (3 - std::sqrt(5.0));
    dirs[static_cast<size_t>(i)] = {r * std::cos(a), r * std::sin(a), z};
  }
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - centre;
    for (int i = 0; i < kDirections; ++i) height[i] = std::max(height[i], d.dot(dirs[static_cast<size_t>(i)]));
  }
  // Each direction rolls to its lowest neighbour (within 8 degrees) until none is lower: the
  // rest it ends in.
  const double near = std::cos(8 * M_PI / 180);
  std::vector<int> next(kDirections);
  for (int i = 0; i < kDirections; ++i) {
    next[i] = i;
    for (int j = 0; j < kDirections; ++j)
      if (dirs[static_cast<size_t>(i)].dot(dirs[static_cast<size_t>(j)]) > near && height[j] < height[next[i]])
        next[i] = j;
  }
  std::map<int, int> share;
  for (int i = 0; i < kDirections; ++i) {
    int j = i;
    while (next[j] != j) j = next[j];
    ++share[j];
  }
  std::vector<std::pair<int, int>> by;
  for (const auto& [d, n] : share)
    if (n >= min_share * kDirections) by.push_back({n, d});
  std::sort(by.rbegin(), by.rend());
  std::vector<BenchRest> out;
  for (const auto& [n, d] : by) out.push_back({dirs[static_cast<size_t>(d)], static_cast<double>(n) / kDirections});
  return out;
}

Eigen::Vector3d SettledDown(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& down) {
  Eigen::Vector3d d = down.normalized();
  if (points.size() < 3) return d;
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3f& p : points) box.extend(p.cast<double>());
  // A rest's direction is within 8 degrees of the face it stands on: the points that far up
  // hold the face. Each plane fitted to them brings the direction nearer, and the window closes.
  double window = std::max(0.001, box.diagonal().norm() * std::sin(8 * M_PI / 180));
  for (int pass = 0; pass < 6; ++pass) {
    double low = -std::numeric_limits<double>::max();
    for (const Eigen::Vector3f& p : points) low = std::max(low, d.dot(p.cast<double>()));
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> foot;
    for (const Eigen::Vector3f& p : points) {
      if (d.dot(p.cast<double>()) > low - window) foot.push_back(p.cast<double>()), mean += p.cast<double>();
    }
    if (foot.size() < 3) break;
    mean /= static_cast<double>(foot.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& p : foot) cov += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    // A face: spread in two directions (a strip along a line, or a point, is not one).
    const Eigen::Vector3d ev = eig.eigenvalues() / static_cast<double>(foot.size());
    if (ev(1) < 0.003 * 0.003) break;
    Eigen::Vector3d n = eig.eigenvectors().col(0);
    if (n.dot(d) < 0) n = -n;
    if (n.dot(d) < std::cos(10 * M_PI / 180)) break;  // not the face this rest stands on
    d = n;
    if (window <= 0.001) break;
    window = std::max(0.001, window / 3);
  }
  return d;
}

Eigen::Quaterniond LaidWithDown(const Eigen::Vector3d& down) {
  const Eigen::Vector3d d = down.normalized();
  // Near upside down the least turn's axis is any in the bench's plane: half a turn about x,
  // then the least turn from there.
  if (d.z() > 0.5) {
    const Eigen::Quaterniond half(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    return Eigen::Quaterniond::FromTwoVectors(half * d, -Eigen::Vector3d::UnitZ()) * half;
  }
  return Eigen::Quaterniond::FromTwoVectors(d, -Eigen::Vector3d::UnitZ());
}

Eigen::Vector3d VolumeCentroid(const MeshPrimitive& mesh) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  double volume = 0;
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const Eigen::Vector3d a = mesh.positions[mesh.indices[t]].cast<double>(),
                          b = mesh.positions[mesh.indices[t + 1]].cast<double>(),
                          c = mesh.positions[mesh.indices[t + 2]].cast<double>();
    const double v = a.dot(b.cross(c)) / 6;
    volume += v, centroid += v * (a + b + c) / 4;
  }
  for (const Eigen::Vector3f& p : mesh.positions) mean += p.cast<double>();
  if (!mesh.positions.empty()) mean /= static_cast<double>(mesh.positions.size());
  return std::abs(volume) > 1e-12 ? Eigen::Vector3d(centroid / volume) : mean;
}

}  // namespace sar
