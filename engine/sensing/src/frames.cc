#include "sar/sensing/frames.h"

#include <limits>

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

}  // namespace sar
