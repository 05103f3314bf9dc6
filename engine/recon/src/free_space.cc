#include "free_space.h"

#include <algorithm>
#include <cmath>

#include "sar/core/error.h"

namespace sar::recon {

FreeSpace::FreeSpace(
    const PinholeCamera& k, const std::vector<DepthView>& views, double margin_m, int min_views, double unseen_margin_m)
    : k_(k),
      margin_(static_cast<float>(margin_m)),
      unseen_margin_(static_cast<float>(unseen_margin_m > 0 ? unseen_margin_m : margin_m)),
      min_views_(min_views) {
  const int w = k.width, h = k.height;
  ideal_ = k.distortion.IsZero() && k.skew == 0;
  for (const DepthView& v : views) {
    const std::vector<uint16_t>& mm = *v.depth_mm;
    SAR_CHECK_MSG(mm.size() == static_cast<size_t>(w) * h, "a depth view of another size than the sensor's");
    std::vector<uint16_t> near(mm.size(), 0);
    for (int y = 1; y + 1 < h; ++y) {
      for (int x = 1; x + 1 < w; ++x) {
        const size_t i = static_cast<size_t>(y) * w + x;
        if (mm[i] == 0) continue;
        uint16_t nearest = mm[i];
        int read = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const uint16_t r = mm[static_cast<size_t>(static_cast<long>(i) + dy * w + dx)];
            if (r != 0) nearest = std::min(nearest, r), ++read;
          }
        }
        if (read < 5) continue;
        near[i] = static_cast<uint16_t>(std::min<int>(nearest, kGap - 1) | (read < 9 ? kGap : 0));
      }
    }
    past_.push_back(std::move(near));
    const Pose d = v.object_from_depth.Inverse();
    rot_.push_back(d.RotationMatrix().cast<float>()), tra_.push_back(d.translation().cast<float>());
  }
}

int FreeSpace::Votes(const Eigen::Vector3f& c, const Eigen::Vector3f* normal, float min_cos, Space space) const {
  const bool loose = space == Space::kUnseen;
  const float margin = loose ? unseen_margin_ : margin_;
  int votes = 0;
  for (size_t v = 0; v < past_.size() && votes < min_views_; ++v) {
    const Eigen::Vector3f p = rot_[v] * c + tra_[v];
    if (p.z() <= 0) continue;
    if (normal && std::abs((rot_[v] * *normal).dot(p)) < min_cos * p.norm()) continue;
    double u, w;
    if (ideal_) {
      u = k_.fx * p.x() / p.z() + k_.cx, w = k_.fy * p.y() / p.z() + k_.cy;
    } else {
      const Eigen::Vector2d px = k_.Project(p.cast<double>());
      u = px.x(), w = px.y();
    }
    const long pu = std::lround(u), pv = std::lround(w);
    if (pu < 0 || pv < 0 || pu >= k_.width || pv >= k_.height) continue;
    const uint16_t near = past_[v][static_cast<size_t>(pv) * k_.width + pu];
    if (near == 0 || (!loose && (near & kGap))) continue;
    votes += static_cast<float>(near & (kGap - 1)) * 0.001f - p.z() > margin;
  }
  return votes;
}

}  // namespace sar::recon
