#pragma once
// What is drawn: meshes at poses in the workbench frame, each with a drawing style. Scenes come
// from a small YAML file people edit (docs/scene.md) or are built in code.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/core/pose.h"
#include "sar/gfx/renderer.h"

namespace sar {

struct SceneObject {
  std::string name;
  std::shared_ptr<const Mesh> mesh;
  Pose workbench_from_object;  ///< metres
  double scale = 1.0;          ///< mesh units -> metres (0.001 for a millimetre OBJ/STL)
  gfx::DrawStyle style;
  bool visible = true;
};

struct Scene {
  static constexpr int kVersion = 1;
  std::string source;                         ///< the file it came from, if any
  Eigen::Vector4f background = {0, 0, 0, 1};  ///< black: the projector shows nothing there
  std::vector<SceneObject> objects;
};

/// Reads a scene file and loads its meshes (paths relative to the scene file). Every problem is an
/// InputError naming the scene file, line and key (a bad mesh also names the mesh file).
Scene LoadScene(const std::string& path);

/// "unlit", "lit", "wireframe", "outline"; InputError otherwise (`where` names the key).
gfx::Shading ParseShading(const std::string& name, const SourceLocation& where);

}  // namespace sar
