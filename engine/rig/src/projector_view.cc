#include "sar/rig/projector_view.h"

namespace sar::rig {

View ProjectorView(const Rig& rig) {
  return {rig.projector.intrinsics, rig.projector.workbench_from_device.Inverse(), {0.05, 5.0}};
}

View DepthView(const Rig& rig) {
  return {
      rig.depth.intrinsics, rig.depth.workbench_from_device.Inverse(), {rig.depth.min_range_m, rig.depth.max_range_m}};
}

}  // namespace sar::rig
