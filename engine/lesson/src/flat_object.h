#pragma once
// A scene object drawn as it is, unlit: what the lesson projects onto the bench (panels,
// buttons, outlines, the bench check's picture). Private to the lesson module.

#include <memory>
#include <string>
#include <utility>

#include "sar/scene/scene.h"

namespace sar::lesson::detail {

inline SceneObject Flat(const std::string& name, std::shared_ptr<const Mesh> mesh, const Pose& pose) {
  SceneObject o;
  o.name = name;
  o.mesh = std::move(mesh);
  o.workbench_from_object = pose;
  o.style.shading = gfx::Shading::kUnlit;
  o.style.use_vertex_colors = false;
  return o;
}

}  // namespace sar::lesson::detail
