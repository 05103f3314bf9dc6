#pragma once
// Assembly lessons (lesson.yaml, reference in docs/lessons.md): what the operator sees on the bench
// at each step. A lesson is read in full and checked before it reaches the bench; every problem
// names the file, line, column and key.
//
// Frames: panels, buttons, models and highlights are placed in the workbench frame (metres, z up,
// origin on the table) or relative to a part of the lesson (`relative_to`), whose pose comes from
// the tracker when there is one and otherwise from where the lesson says it stands.

#include <Eigen/Core>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sar/core/error.h"
#include "sar/core/pose.h"

namespace sar {
class YamlNode;
}  // namespace sar

namespace sar::lesson {

struct Problem {
  enum class Severity { kError, kWarning };
  Severity severity = Severity::kError;
  SourceLocation where;
  std::string message;
  std::string ToString() const;  ///< "file:line:col: key 'k': error: message"
};

enum class PanelKind { kText, kImage, kVideo, kCounter, kStatus };
enum class ButtonAction { kFirst, kPrevious, kNext, kLast, kPlayPause, kSeek, kJump };
const char* ToString(PanelKind kind);
const char* ToString(ButtonAction action);

/// A rectangle lying on the bench (or on any plane: `workbench_from_panel`), its x axis along the
/// panel's width and y along its height, text reading along +x with its top at +y.
struct Placement {
  Pose workbench_from_panel;  ///< the panel's centre
  Eigen::Vector2d size_mm = {100, 60};
  SourceLocation where;
};

struct Panel {
  std::string name;
  PanelKind kind = PanelKind::kText;
  Placement placement;
  double text_mm = 6.0;   ///< height of body text (the em size), millimetres
  double title_mm = 9.0;  ///< height of the title line, millimetres
  Eigen::Vector3f color = {1, 1, 1};
  Eigen::Vector3f background = {0, 0, 0};  ///< black: no light (the bench shows through)
};

struct Button {
  std::string name;
  ButtonAction action = ButtonAction::kNext;
  Placement placement;
  std::string label;  ///< drawn on the button; default from the action
  Eigen::Vector3f color = {0.2f, 0.6f, 1.0f};
};

/// A tray on the bench that parts are taken from (its zone: the footprint, from the bench up to
/// 15 cm above its walls). The bin of a part is what a wrong part's message points to, and what
/// `confirm: {pick: ...}` watches.
struct Bin {
  std::string name;
  std::string label;      ///< how the operator calls it ("the left bin"); default "the bin NAME"
  Placement placement;    ///< its footprint on the bench
  double height_mm = 40;  ///< its walls
};

/// Where a part goes in the product: its pose relative to another part (`assembled:`).
struct Assembled {
  std::string relative_to;  ///< the part it is assembled onto
  Pose parent_from_part;
};

/// Where a part stands when nothing tracks it; steps place content relative to it.
struct Part {
  std::string name;
  std::string mesh;    ///< resolved path; "" for a frame (a part with track: false and no mesh)
  double scale = 1.0;  ///< mesh units -> metres; default: the lesson's units (glTF: metres, 1)
  Pose workbench_from_part;
  /// false: the part is not tracked; content relative to it stays at workbench_from_part (a
  /// fixture, a part the depth sensor cannot see well), never hidden as lost.
  bool track = true;
  /// The part's `tracking:` section as written: tracker options over the defaults
  /// (docs/tracking.md, "Options"). The lesson keeps it unread; the session reads it with
  /// tracking::LoadTrackerOptions, and `sar author check` checks it. nullptr: none.
  std::shared_ptr<const YamlNode> tracking;
  /// A part the operator puts on during the lesson: where it goes. Its workbench_from_part is
  /// then where that puts it while the parent stands where the lesson says. Such a part is not
  /// tracked at that pose from the start: steps check it with `confirm: {part: ...}`.
  std::optional<Assembled> assembled;
  std::string bin;  ///< the layout bin it is taken from ("" = none)
  SourceLocation where;
};

/// A mesh drawn on the bench: a model to place, or an outline to check against.
struct Model {
  std::string mesh;         ///< resolved path
  std::string relative_to;  ///< a part name, or "" for the workbench frame
  Pose parent_from_model;
  /// Without a `scale` key: the scale of the part whose mesh this is, else the lesson's units
  /// (glTF: metres, 1).
  double scale = 1.0;
  std::string shading = "outline";  ///< unlit | lit | wireframe | outline
  Eigen::Vector3f color = {0.1f, 1.0f, 0.2f};
  double blink_hz = 0;  ///< 0: steady
  SourceLocation where;
};

struct Highlight {
  enum class Kind { kBox, kArrow } kind = Kind::kBox;
  std::string relative_to;
  Pose parent_from_highlight;                        ///< box: its centre; arrow: unused
  Eigen::Vector3d size_mm = {40, 40, 40};            ///< box edges
  Eigen::Vector3d from = {0, 0, 0}, to = {0, 0, 0};  ///< arrow, metres in the parent frame
  Eigen::Vector3f color = {1.0f, 0.8f, 0.1f};
  double blink_hz = 0;
  SourceLocation where;
};

struct VideoClip {
  std::string file;             ///< resolved path
  double in_s = 0, out_s = -1;  ///< -1: to the end
  bool loop = true;
  bool autoplay = true;
  SourceLocation where;
};

/// What the sensors must see for a step to end (docs/verification.md).
struct Evidence {
  enum class Kind {
    kPart,    ///< `part` at a pose: its assembled pose, or `at` relative to another part
    kPick,    ///< the hand enters the zone of `bin`
    kAbsent,  ///< `part` is not at its pose
    kAll,     ///< every one of `of`
    kAny,     ///< at least one of `of`
  } kind = Kind::kPart;
  std::string part;
  std::string relative_to;  ///< kPart, kAbsent: the frame of parent_from_part (the assembly's)
  Pose parent_from_part;
  double within_mm = 2, within_deg = 3;  ///< kPart: how near the pose counts as there
  std::string bin;                       ///< kPick
  std::vector<Evidence> of;              ///< kAll, kAny
  SourceLocation where;
};

struct Confirmation {
  enum class Kind { kButton, kTimer, kEvidence } kind = Kind::kButton;
  /// kButton: the button (name) that ends the step. kEvidence: the step's next button still ends
  /// it, as an override the log marks as one.
  std::string button = "next";
  double timer_s = 0;     ///< kTimer: the step ends by itself after this long
  Evidence evidence;      ///< kEvidence
  double settle_s = 0.3;  ///< kEvidence: it must hold this long (the part at rest)
  SourceLocation where;
};

struct Step {
  std::string id;
  std::string title;
  std::string text;
  struct ImageRef {
    std::string path;  ///< resolved
    SourceLocation where;
  };
  std::vector<ImageRef> images;  ///< shown side by side in the image panel
  std::optional<VideoClip> video;
  std::vector<Model> models;
  std::vector<Highlight> highlights;
  std::vector<std::string> buttons;  ///< names of layout buttons shown at this step
  Confirmation confirm;
  std::string next;                          ///< step id the confirmation leads to ("" = the following step)
  std::map<std::string, std::string> jumps;  ///< button name -> step id
  SourceLocation where;
};

struct Lesson {
  static constexpr int kVersion = 1;
  std::string source;  ///< the lesson file
  std::string folder;  ///< its folder: every asset must be inside it
  std::string title, product, author, version, language = "en";
  std::string font, title_font;  ///< resolved; default: DejaVu Sans (regular, bold)
  /// Metres per unit of every position in the file (`units: m`, the default, 1; `units: mm`,
  /// 0.001). Sizes keep their `_mm` keys. Held here in metres, whatever the file says.
  double units_m = 1.0;
  std::vector<Panel> panels;
  std::vector<Button> buttons;
  std::vector<Bin> bins;
  std::vector<Part> parts;
  std::vector<Step> steps;

  int StepIndex(const std::string& id) const;  ///< -1 when there is none
  const Panel* FindPanel(PanelKind kind) const;
  const Button* FindButton(const std::string& name) const;
  const Part* FindPart(const std::string& name) const;
  const Bin* FindBin(const std::string& name) const;
};

/// Reads and checks the structure of a lesson (keys, types, references between its parts, asset
/// paths inside the lesson folder). Problems are appended; the lesson is usable only when none of
/// them is an error. Never throws for bad input.
Lesson LoadLesson(const std::string& path, std::vector<Problem>* problems);

/// The same for a lesson held in memory; `path` names it in messages and its folder is where
/// assets are looked for.
Lesson ParseLesson(const std::string& text, const std::string& path, std::vector<Problem>* problems);

/// Reads a lesson and throws the first error as an InputError (for programs that run it).
Lesson LoadLessonOrThrow(const std::string& path);

/// Checks an asset path written in a lesson: relative, no "..", inside `folder` after resolving
/// symbolic links, and an existing regular file. Returns the resolved path or an error message.
std::optional<std::string> ResolveAsset(const std::string& folder, const std::string& relative, std::string* error);

/// A fingerprint of what the lesson shows: its file and every asset it names (fonts, images,
/// video, meshes), each with its path inside the lesson folder (16 hex digits, sar/core/hash.h).
/// The session log keeps it, so a report can tell which content a unit was built with.
std::string ContentHash(const Lesson& lesson);

bool HasErrors(const std::vector<Problem>& problems);
/// Problems as a JSON array of {file, line, column, key, severity, message}.
std::string ProblemsToJson(const std::vector<Problem>& problems);

}  // namespace sar::lesson
