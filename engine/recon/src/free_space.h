#pragma once
// Free space: what the depth views read past. One rule for the carving (fusion.cc) and for
// joining passes (scanner.cc): a point is seen empty by a view when the view's reading at its
// pixel lies more than a margin beyond it along the ray. A reading is the nearest of the 3 x 3
// pixels round it, and none where one of them has none: at a silhouette a ray that grazes the
// part reads what lies behind it, and must not count.
// Space no view's field reached (far from any reading of the part) may take a looser reading
// (`Space::kUnseen`): the nearest of those of the 3 x 3 that read something, where the pixel
// itself and at least 5 of the 9 did. A structured-light sensor leaves a band without readings
// beside a part's edges (the projector's shadow); with every pixel required, a view a pixel or
// two off left such space beside the part unseen, and the carving kept it as solid. There the
// margin may be narrower too (CarveOptions::unseen_margin_m): no surface was read near it.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/recon/fusion.h"

namespace sar::recon {

class FreeSpace {
 public:
  /// `margin_m`: how far past a point a reading must lie; votes are counted up to `min_views`.
  /// `unseen_margin_m` (when above 0): the same for space no view's field reached (kUnseen).
  FreeSpace(const PinholeCamera& k,
            const std::vector<DepthView>& views,
            double margin_m,
            int min_views,
            double unseen_margin_m = 0);
  /// Views that saw past `c` (object frame) by more than the margin, counted up to min_views.
  /// With a `normal`, only views that look at the surface there within acos(min_cos) of it
  /// count: a surface seen edge on moves off its silhouette by a pixel's pose error, and a view
  /// then reads what lies behind it.
  /// kSeen: the strict reading (every pixel of the 3 x 3 read something); kUnseen: the looser one.
  enum class Space { kSeen, kUnseen };
  int Votes(const Eigen::Vector3f& c,
            const Eigen::Vector3f* normal = nullptr,
            float min_cos = 0,
            Space space = Space::kSeen) const;
  bool Empty(const Eigen::Vector3f& c, Space space = Space::kSeen) const {
    return Votes(c, nullptr, 0, space) >= min_views_;
  }
  size_t views() const { return past_.size(); }

 private:
  const PinholeCamera& k_;
  float margin_, unseen_margin_;
  int min_views_;
  bool ideal_ = true;
  // Per pixel, mm: the nearest reading of the 3 x 3 that read something (0: the pixel itself or
  // more than 4 of them did not), kGap set where one of them did not.
  std::vector<std::vector<uint16_t>> past_;
  static constexpr uint16_t kGap = 0x8000;
  std::vector<Eigen::Matrix3f> rot_;
  std::vector<Eigen::Vector3f> tra_;
};

}  // namespace sar::recon
