#pragma once
// The in-session overlay check (docs/teaching.md, "The outline check"; issue #10): how far a
// tracked part's projected outline lands from the part's edges, measured from the camera. The
// projector shows two frames in place of the lesson's: a grey flood, and the same flood with the
// part's outline (at the pose the tracker believes) added in green. The camera's shot of the
// first gives the part's edges (Canny); the difference in green between the two gives where the
// outline's light landed, thinned to its centre line. Each centre-line pixel on the part reads
// its distance to the nearest edge, in millimetres at the part's distance from the camera.
// OpenCV stays in the sources.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sar/assets/image.h"
#include "sar/assets/mesh.h"
#include "sar/core/pose.h"
#include "sar/rig/rig.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar
namespace sar::gfx {
class Platform;
}  // namespace sar::gfx

namespace sar::session {

struct OutlineCheckOptions {
  double every_s = 0;        ///< 0: off; else one check per tracked part this often (session time)
  double flood = 0.5;        ///< the projector's grey while it checks (0..1 of white)
  double search_mm = 10;     ///< an outline pixel with no edge this near reads "unmatched"
  int min_pixels = 40;       ///< fewer outline pixels seen on the part: no figure
  double min_matched = 0.5;  ///< a smaller share of them matched: the outline is off the part
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<OutlineCheckOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

struct OutlineReading {
  bool valid = false;  ///< a figure to trust (else `reason`)
  std::string reason;
  int pixels = 0;                                ///< outline centre-line pixels seen on the part (camera)
  double matched = 0;                            ///< share of them with an edge within search_mm
  double median_mm = 0, p95_mm = 0, max_mm = 0;  ///< over the matched pixels
  double mm_per_px = 0;                          ///< camera pixel size at the part
  /// The centre-line points (camera pixels, found at a quarter pixel) and their distances in pixels (all, matched or
  /// not), for a test that reads the same pixels against the truth.
  std::vector<Eigen::Vector2f> centre_line;
  std::vector<float> distance_px;
};

/// What the projector shows and the camera sees: the projector image in, the camera image out.
using CaptureFn = std::function<Image(const Image& projector_image)>;

class OutlineCheck {
 public:
  /// `rig`: the calibrated rig (the runtime's belief); draws with `platform` (current on the
  /// calling thread).
  OutlineCheck(const rig::Rig& rig, gfx::Platform& platform, OutlineCheckOptions options = {});
  ~OutlineCheck();
  OutlineCheck(const OutlineCheck&) = delete;
  OutlineCheck& operator=(const OutlineCheck&) = delete;

  /// Shows the two frames through `capture` and measures the outline of `mesh` (mesh units x
  /// `scale` = metres) at `workbench_from_part`.
  OutlineReading Measure(const CaptureFn& capture,
                         const std::shared_ptr<const Mesh>& mesh,
                         double scale,
                         const Pose& workbench_from_part);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar::session
