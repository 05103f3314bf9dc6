#pragma once
// A lesson step seen straight down onto the bench (`sar author preview --top`, docs/lessons.md):
// where each (x, y) lands, on a millimetre grid with the workbench axes; what the projector
// lights and what the depth sensor sees of the bench; the lesson's parts at their fixture poses;
// every panel, button, model and highlight. Items the projector cannot show, and buttons outside
// the depth sensor's view, are drawn all the same and marked in red.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "sar/lesson/compose.h"

namespace sar::lesson {

struct TopViewOptions {
  double px_per_mm = 1.0;  ///< picture scale on the bench (lowered to keep within max_side_px)
  double margin_mm = 40;   ///< around everything drawn
  int max_side_px = 3000;
};

struct TopViewReport {
  Eigen::AlignedBox2d shown_m;  ///< the bench area in the picture, workbench frame (x right, y up)
  double px_per_mm = 1.0;
  std::vector<std::string> marked;  ///< what is marked, e.g. "button 'next': outside the depth sensor's view"
};

/// Renders one step (`state.step`) from straight above. `views.projector` is required (the
/// footprint of its light, and what lands off its image); `views.depth` is optional. The
/// composer must be the lesson's.
Image RenderTopView(LessonComposer& composer,
                    const Lesson& lesson,
                    const StepState& state,
                    const BenchViews& views,
                    SceneRenderer& renderer,
                    const TopViewOptions& options = {},
                    TopViewReport* report = nullptr);

}  // namespace sar::lesson
