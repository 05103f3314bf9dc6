#pragma once
// The rig's projector as the renderer sees it: what lessons, previews, sessions and outlines are
// drawn from; and the depth sensor's view, which lessons are checked against.

#include "sar/rig/rig.h"
#include "sar/scene/scene_renderer.h"

namespace sar::rig {

/// The projector's intrinsics and pose from the rig, clipped to 0.05 .. 5 m.
View ProjectorView(const Rig& rig);

/// The depth sensor's view: its intrinsics and pose from the rig, clipped to its range.
View DepthView(const Rig& rig);

}  // namespace sar::rig
