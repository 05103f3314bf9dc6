#pragma once
// What the projector shows at a step: the lesson's panels (text, images, video, step counter,
// status), its buttons with their touch feedback, and the step's models and highlights, as a
// Scene for sar::SceneRenderer. Panel images are rasterised at the projector's real resolution
// where each panel lands, so 6 mm text is as sharp as the projector can make it.

#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "sar/lesson/lesson.h"
#include "sar/scene/scene.h"
#include "sar/scene/scene_renderer.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::lesson {

/// Something wrong with what a step puts on the bench, as the session sees it, drawn where it
/// is (docs/verification.md, "What the operator sees"): the wrong part outlined in red where it
/// lies and the right part's bin lit; a part turned or moved, its outline where it goes in red
/// with an arrow for the turn or the move; a missing or unseated part, the place where it goes
/// lit; something unknown there, the place outlined in red.
struct BenchProblem {
  enum class Kind { kWrongPart, kTurned, kOffset, kNotSeated, kMissing, kUnknown } kind = Kind::kMissing;
  std::string part;            ///< the part the step asks for (a lesson part with a mesh)
  Pose workbench_from_target;  ///< where it goes
  std::string seen;            ///< the part found (wrong part, turned, offset)
  Pose workbench_from_seen;    ///< where it was found
  double turn_deg = 0;         ///< turned: the turn about the vertical from where it is to where it goes
  std::string bin;             ///< a layout bin to light: where the right part is ("" = none)
};

/// wrong_part | turned | offset | not_seated | missing | unknown
const char* ToString(BenchProblem::Kind kind);

/// Everything that changes while a step is shown; the session fills it in each frame.
struct StepState {
  int step = 0;
  double now_s = 0;           ///< session clock: blinking, flashes
  double video_s = 0;         ///< media time of the step's clip
  double video_fraction = 0;  ///< 0..1 of the clip's in..out range (the seek strip's marker)
  bool video_playing = false;
  std::map<std::string, double> button_progress;  ///< button name -> dwell progress 0..1
  std::map<std::string, double> button_fired_s;   ///< button name -> when it last fired (flash)
  std::map<std::string, double> seek_finger;      ///< seek strip name -> finger position 0..1
  std::string status;                             ///< shown in the status panel; "" = none
  std::map<std::string, Pose> part_poses;         ///< tracked parts (workbench_from_part); others: the lesson's pose
  std::set<std::string> parts_lost;               ///< content relative to these is hidden
  std::vector<BenchProblem> problems;             ///< drawn over the step's content
};

struct ComposerOptions {
  double supersample = 1.5;    ///< panel pixels per projector pixel (sharper after resampling)
  double min_text_px = 12;     ///< check: an em smaller than this many projector pixels is a warning
  double flash_s = 0.35;       ///< how long a fired button flashes
  bool wait_for_video = true;  ///< true: the exact frame for video_s (previews); false: never block
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<ComposerOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

class LessonComposer {
 public:
  /// `projector`: where the projector is and what it resolves (panel pixel densities).
  /// Loads fonts, meshes and images now; an InputError if one fails (run CheckLesson first).
  LessonComposer(const Lesson& lesson, const View& projector, ComposerOptions options = {});
  ~LessonComposer();

  /// The scene for one state of a step.
  Scene Compose(const StepState& state);
  /// Projector pixels per millimetre at the centre of a placement (the larger of its two axes).
  double PixelsPerMm(const Placement& placement) const;

  /// For checks: the text panel of a step rasterised, with what did not fit.
  struct TextReport {
    int lines = 0, lines_cut = 0;
    double body_em_px = 0;  ///< projector pixels per em of body text
    std::vector<char32_t> missing_glyphs;
  };
  TextReport CheckText(int step);

  /// A mesh the lesson names (a part's or a model's), as loaded for drawing.
  std::shared_ptr<const Mesh> LoadedMesh(const std::string& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The devices a lesson is checked against (`sar author check --rig`); either may be missing.
struct BenchViews {
  const View* projector = nullptr;
  const View* depth = nullptr;  ///< the depth sensor, whose view a button must lie in to be pressed
};

/// Content checks beyond the structure (what `sar author check` adds to LoadLesson): images
/// decode, videos open and their in/out points lie inside them, meshes load, have faces and a
/// size between 2 mm and a bench, fonts load, buttons do not overlap and are large enough to
/// touch, the layout has a status panel. With a projector: text fits its panel and is large
/// enough to read, and panels, buttons, models and highlights (at their parts' fixture poses) on
/// the projector's image, warned about where they are not; with a depth sensor: buttons in its
/// view and range.
void CheckLesson(const Lesson& lesson, const BenchViews& views, std::vector<Problem>* problems);

/// Several step previews side by side in a grid, each labelled, for one contact sheet.
Image ContactSheet(const std::vector<Image>& previews,
                   const std::vector<std::string>& labels,
                   int columns,
                   int thumb_width);

}  // namespace sar::lesson
