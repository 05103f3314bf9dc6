#include "sar/recon/scan_eval.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace sar::recon {

size_t CountSeenThrough(const std::vector<Eigen::Vector3f>& vertices,
                        const std::vector<Pose>& x_from_depth,
                        const std::vector<std::vector<uint16_t>>& depth,
                        const PinholeCamera& k,
                        int half,
                        double margin_m,
                        int votes_needed,
                        std::vector<uint8_t>* which) {
  if (which) which->assign(vertices.size(), 0);
  std::vector<Pose> depth_from_x;
  for (const Pose& p : x_from_depth) depth_from_x.push_back(p.Inverse());
  const size_t views = std::min(depth_from_x.size(), depth.size());
  size_t count = 0;
  for (size_t vi = 0; vi < vertices.size(); ++vi) {
    const Eigen::Vector3f& v = vertices[vi];
    int votes = 0;
    for (size_t i = 0; i < views && votes < votes_needed; ++i) {
      const Eigen::Vector3d q = depth_from_x[i] * v.cast<double>();
      if (q.z() <= 0) continue;
      const Eigen::Vector2d px = k.Project(q);
      const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
      if (x < half || y < half || x + half >= k.width || y + half >= k.height) continue;
      bool through = true;
      for (int dy = -half; dy <= half && through; ++dy) {
        for (int dx = -half; dx <= half && through; ++dx) {
          const uint16_t mm = depth[i][static_cast<size_t>(y + dy) * k.width + x + dx];
          through = mm != 0 && mm * 0.001 > q.z() + margin_m;
        }
      }
      votes += through;
    }
    count += votes >= votes_needed;
    if (which && votes >= votes_needed) (*which)[vi] = 1;
  }
  return count;
}

std::vector<Eigen::Vector3f> OuterSamples(const std::vector<Eigen::Vector3f>& points,
                                          const std::vector<Eigen::Vector3f>& normals) {
  std::vector<uint8_t> outer(points.size(), 0);
  constexpr int kDirections = 200;
  constexpr float kCell = 0.0015f;
  for (int d = 0; d < kDirections; ++d) {
    // A Fibonacci sphere: even heights, turned by the golden angle.
    const float z = 1 - 2 * (static_cast<float>(d) + 0.5f) / kDirections, r = std::sqrt(1 - z * z);
    const float a = static_cast<float>(d) * 2.39996323f;
    const Eigen::Vector3f dir(r * std::cos(a), r * std::sin(a), z);
    const Eigen::Vector3f u = dir.unitOrthogonal(), v = dir.cross(u);
    auto cell = [&](const Eigen::Vector3f& p) {
      const auto cu = static_cast<int64_t>(std::floor(u.dot(p) / kCell));
      const auto cv = static_cast<int64_t>(std::floor(v.dot(p) / kCell));
      return (cu << 32) ^ (cv & 0xffffffff);
    };
    std::unordered_map<int64_t, float> front;
    for (const auto& p : points) {
      auto [it, fresh] = front.emplace(cell(p), dir.dot(p));
      if (!fresh) it->second = std::max(it->second, dir.dot(p));
    }
    for (size_t i = 0; i < points.size(); ++i) {
      if (normals[i].dot(dir) > 0 && dir.dot(points[i]) >= front[cell(points[i])] - kCell) outer[i] = 1;
    }
  }
  std::vector<Eigen::Vector3f> out;
  for (size_t i = 0; i < points.size(); ++i) {
    if (outer[i]) out.push_back(points[i]);
  }
  return out;
}

}  // namespace sar::recon
