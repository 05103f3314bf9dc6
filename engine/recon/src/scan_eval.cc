#include "sar/recon/scan_eval.h"

#include <algorithm>
#include <cmath>
#include <utility>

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

std::vector<Eigen::Vector3f> OuterSamples(const Mesh& mesh,
                                          const std::vector<Eigen::Vector3f>& points,
                                          const std::vector<Eigen::Vector3f>& normals,
                                          std::vector<uint8_t>* which) {
  std::vector<uint8_t> outer(points.size(), 0);
  constexpr int kDirections = 200;
  constexpr float kPixel = 0.0002f, kSlack = 0.00015f;
  constexpr float kMinFacing = 0.25f;  // the direction within 75.5 degrees of the sample's normal
  for (int d = 0; d < kDirections; ++d) {
    // A Fibonacci sphere: even heights, turned by the golden angle.
    const float z = 1 - 2 * (static_cast<float>(d) + 0.5f) / kDirections, r = std::sqrt(1 - z * z);
    const float a = static_cast<float>(d) * 2.39996323f;
    const Eigen::Vector3f dir(r * std::cos(a), r * std::sin(a), z);
    const Eigen::Vector3f u = dir.unitOrthogonal(), v = dir.cross(u);
    // The mesh seen along -dir: per pixel across dir, the height along dir of its front face.
    Eigen::Vector2f lo(1e9f, 1e9f), hi(-1e9f, -1e9f);
    for (const MeshPrimitive& prim : mesh.primitives)
      for (const Eigen::Vector3f& p : prim.positions) {
        const Eigen::Vector2f q(u.dot(p), v.dot(p));
        lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
      }
    if (lo.x() > hi.x()) return {};
    lo -= Eigen::Vector2f::Constant(2 * kPixel);
    const int w = static_cast<int>((hi.x() - lo.x()) / kPixel) + 3,
              h = static_cast<int>((hi.y() - lo.y()) / kPixel) + 3;
    std::vector<float> front(static_cast<size_t>(w) * h, -1e9f);
    for (const MeshPrimitive& prim : mesh.primitives) {
      for (size_t t = 0; t + 2 < prim.indices.size(); t += 3) {
        Eigen::Vector3f c[3];  // pixel x, pixel y, height
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector3f& p = prim.positions[prim.indices[t + k]];
          c[k] = Eigen::Vector3f((u.dot(p) - lo.x()) / kPixel, (v.dot(p) - lo.y()) / kPixel, dir.dot(p));
        }
        const float area =
            (c[1].x() - c[0].x()) * (c[2].y() - c[0].y()) - (c[2].x() - c[0].x()) * (c[1].y() - c[0].y());
        if (std::abs(area) < 1e-9f) continue;
        const int x0 = std::max(0, static_cast<int>(std::floor(std::min({c[0].x(), c[1].x(), c[2].x()}))));
        const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({c[0].x(), c[1].x(), c[2].x()}))));
        const int y0 = std::max(0, static_cast<int>(std::floor(std::min({c[0].y(), c[1].y(), c[2].y()}))));
        const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({c[0].y(), c[1].y(), c[2].y()}))));
        for (int y = y0; y <= y1; ++y)
          for (int x = x0; x <= x1; ++x) {
            const float px = static_cast<float>(x) + 0.5f, py = static_cast<float>(y) + 0.5f;
            auto edge = [&](const Eigen::Vector3f& e0, const Eigen::Vector3f& e1) {
              return ((e1.x() - e0.x()) * (py - e0.y()) - (px - e0.x()) * (e1.y() - e0.y())) / area;
            };
            const float b0 = edge(c[1], c[2]), b1 = edge(c[2], c[0]), b2 = 1 - b0 - b1;
            if (b0 < 0 || b1 < 0 || b2 < 0) continue;
            float& f = front[static_cast<size_t>(y) * w + x];
            f = std::max(f, b0 * c[0].z() + b1 * c[1].z() + b2 * c[2].z());
          }
      }
    }
    for (size_t i = 0; i < points.size(); ++i) {
      if (outer[i]) continue;
      const float facing = normals[i].dot(dir);
      if (facing < kMinFacing) continue;
      const int x = static_cast<int>((u.dot(points[i]) - lo.x()) / kPixel);
      const int y = static_cast<int>((v.dot(points[i]) - lo.y()) / kPixel);
      if (x < 0 || y < 0 || x >= w || y >= h) continue;
      // Its own face at the pixel's centre, up to 0.7 of a pixel away across dir, lies up to
      // that times its slope above it.
      const float slack = kSlack + 0.71f * kPixel * std::sqrt(1 - facing * facing) / facing;
      if (dir.dot(points[i]) >= front[static_cast<size_t>(y) * w + x] - slack) outer[i] = 1;
    }
  }
  std::vector<Eigen::Vector3f> out;
  for (size_t i = 0; i < points.size(); ++i) {
    if (outer[i]) out.push_back(points[i]);
  }
  if (which) *which = std::move(outer);
  return out;
}

}  // namespace sar::recon
