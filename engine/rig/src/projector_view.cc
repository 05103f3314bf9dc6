#include "sar/rig/projector_view.h"

namespace sar::rig {

View ProjectorView(const Rig& rig) {
  return {rig.projector.intrinsics, rig.projector.workbench_from_device.Inverse(), {0.05, 5.0}};
}

}  // namespace sar::rig
