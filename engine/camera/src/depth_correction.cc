#include "sar/camera/depth_correction.h"

#include <algorithm>
#include <cmath>

namespace sar {

std::string DepthCorrection::Problem() const {
  if (width < 2 || height < 2) return "image size must be at least 2 x 2";
  if (cols < 2 || rows < 2) return "the grid needs at least 2 x 2 nodes";
  if (inverse_depth_offset_per_m.size() != static_cast<size_t>(cols) * static_cast<size_t>(rows))
    return "expected " + std::to_string(rows) + " x " + std::to_string(cols) + " offsets";
  for (const double o : inverse_depth_offset_per_m) {
    if (!std::isfinite(o)) return "an offset is not finite";
    // 0.05 / m is 5 cm of depth at 1 m: far beyond any sensor's fixed error, a broken file.
    if (std::abs(o) > 0.05) return "an offset of " + std::to_string(o) + " /m is implausible (more than 0.05)";
  }
  return "";
}

void DepthCorrection::Bilinear(double u, double v, int node[4], double weight[4]) const {
  const double gx = std::clamp(u / (width - 1), 0.0, 1.0) * (cols - 1);
  const double gy = std::clamp(v / (height - 1), 0.0, 1.0) * (rows - 1);
  const int x0 = std::min(static_cast<int>(gx), cols - 2), y0 = std::min(static_cast<int>(gy), rows - 2);
  const double fx = gx - x0, fy = gy - y0;
  node[0] = y0 * cols + x0, node[1] = node[0] + 1, node[2] = node[0] + cols, node[3] = node[2] + 1;
  weight[0] = (1 - fx) * (1 - fy), weight[1] = fx * (1 - fy), weight[2] = (1 - fx) * fy, weight[3] = fx * fy;
}

double DepthCorrection::Offset(double u, double v) const {
  int node[4];
  double weight[4];
  Bilinear(u, v, node, weight);
  double sum = 0;
  for (int i = 0; i < 4; ++i) sum += weight[i] * inverse_depth_offset_per_m[static_cast<size_t>(node[i])];
  return sum;
}

void DepthCorrection::Apply(std::vector<uint16_t>* depth_mm, int frame_width, int frame_height) const {
  const double sx = static_cast<double>(width - 1) / std::max(1, frame_width - 1);
  const double sy = static_cast<double>(height - 1) / std::max(1, frame_height - 1);
  for (int y = 0; y < frame_height; ++y) {
    for (int x = 0; x < frame_width; ++x) {
      uint16_t& d = (*depth_mm)[static_cast<size_t>(y) * frame_width + x];
      if (d == 0) continue;
      const double inv = 1000.0 / d - Offset(x * sx, y * sy);  // 1/m
      const double z_mm = inv > 0 ? 1000.0 / inv : 0.0;
      d = z_mm > 0.5 && z_mm < 65535 ? static_cast<uint16_t>(std::lround(z_mm)) : 0;
    }
  }
}

}  // namespace sar
