#include "sar/sensing/frames.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "sar/core/error.h"

namespace sar {

PointCloud ToPointCloud(const DepthFrame& f) {
  PointCloud cloud;
  cloud.timestamp_s = f.timestamp_s;
  cloud.width = f.width;
  cloud.height = f.height;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cloud.points.assign(f.depth_mm.size(), Eigen::Vector3f(nan, nan, nan));
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) {
      const uint16_t d = f.at(x, y);
      if (d == 0) continue;
      const auto ray = f.intrinsics.Unproject({x, y});
      if (!ray) continue;
      cloud.points[static_cast<size_t>(y) * f.width + x] = (*ray * (d * 0.001)).cast<float>();
    }
  }
  return cloud;
}

DepthFrame StillDepth(const std::vector<const DepthFrame*>& frames, int max_spread_mm) {
  SAR_CHECK_MSG(!frames.empty(), "no depth frames to pool");
  const DepthFrame& newest = *frames.back();
  for (const DepthFrame* f : frames)
    SAR_CHECK_MSG(f->width == newest.width && f->height == newest.height, "depth frames of other sizes pooled");
  DepthFrame out = newest;
  const size_t n = frames.size();
  for (size_t i = 0; i < out.depth_mm.size(); ++i) {
    uint32_t sum = 0;
    size_t count = 0;
    uint16_t lo = std::numeric_limits<uint16_t>::max(), hi = 0;
    for (const DepthFrame* f : frames) {
      const uint16_t d = f->depth_mm[i];
      if (d == 0) continue;
      sum += d, ++count;
      lo = std::min(lo, d), hi = std::max(hi, d);
    }
    if (2 * count < n) {
      out.depth_mm[i] = 0;
    } else if (hi - lo <= max_spread_mm) {
      out.depth_mm[i] = static_cast<uint16_t>((sum + count / 2) / count);
    }  // else: the newest frame's reading
  }
  return out;
}

bool IsFlyingPixel(const DepthFrame& f, int x, int y, int neighbours, double near_m_at_1m) {
  const int z = f.at(x, y);
  if (z == 0 || neighbours <= 0) return false;
  const double zm = z / 1000.0;
  const int near_mm = static_cast<int>(std::lround(1000 * near_m_at_1m * zm * zm));
  int agree = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int nx = x + dx, ny = y + dy;
      if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= f.width || ny >= f.height) continue;
      const int n = f.at(nx, ny);
      agree += n != 0 && std::abs(n - z) <= near_mm;
    }
  }
  return agree < neighbours;
}

}  // namespace sar
