#pragma once
// A lesson drafted from a CAD assembly (docs/cad.md, "From CAD to lesson"): one step per part
// (or top-level sub-assembly) in a bottom-up order, a GLB and an inspection outline per part,
// the parts' assembled poses relative to the base part the fixture holds, a highlight, text to
// edit and a picture per step, and a part-at-pose check that ends each step.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sar/assets/cad.h"
#include "sar/core/pose.h"

namespace sar {
class SceneRenderer;
}  // namespace sar

namespace sar::author {

struct DraftOptions {
  std::string out_dir;  ///< the lesson's folder: lesson.yaml, parts/, outlines/, images/
  /// One step per sub-assembly of the top level (its parts fitted together first) instead of per
  /// leaf part.
  bool subassemblies = false;
  /// The part the fixture holds, by instance name, product or path in the tree; "" the largest
  /// (by the volume of its bounding box).
  std::string base;
  /// The assembly's up axis in the CAD file's frame: "x", "y", "z", "-x", "-y" or "-z". The
  /// order rule builds along it, and the bench's z is it.
  std::string up = "z";
  /// Where the base part stands on the bench: the middle of its footprint, and its turn about z
  /// (the simulated rig's fixture, where the demo's housing stands).
  Eigen::Vector2d fixture_xy = {0.0, 0.20};
  double fixture_rotation_deg = 20;
  /// The two bins the parts are shared between (the simulated rig's, as the demo lesson has).
  bool bins = true;
};

struct DraftPart {
  std::string name;  ///< the lesson's name for it (the instance's, made a name)
  std::string path;  ///< its path in the CAD tree
  std::string mesh;  ///< parts/<name>.glb, relative to the lesson
  std::string outline;
  Pose base_from_part;  ///< its assembled pose relative to the base part
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();
  std::string bin;  ///< "" for the base part and parts too big for a bin
  /// Big enough for the depth sensor to see it in place: its step ends on a part-at-pose check
  /// (else on the button).
  bool verifiable = true;
};

struct Draft {
  std::string lesson;              ///< out_dir/lesson.yaml
  std::vector<DraftPart> parts;    ///< in step order; the base part first
  std::vector<std::string> notes;  ///< what the author should look at (printed by sar author new)
};

/// The bottom-up assembly order of `units` (node indices of `cad`): the base first; then, at
/// each level of the tree, the children by the height of their lowest point along `up` (ties
/// within a millimetre by their order in the file), each sub-assembly's parts together.
std::vector<int> AssemblyOrder(const CadAssembly& cad,
                               const std::vector<int>& units,
                               int base,
                               const Eigen::Vector3d& up);

/// Writes the draft into options.out_dir (created; files there of the same names replaced).
/// `renderer` draws the step pictures (nullptr: none). InputError for a base that names no part,
/// an unknown up axis, or an assembly with nothing to draft.
Draft DraftLesson(const CadAssembly& cad, const DraftOptions& options, SceneRenderer* renderer);

}  // namespace sar::author
