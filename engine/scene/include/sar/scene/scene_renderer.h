#pragma once
// Renders a Scene from a camera or projector described by OpenCV intrinsics and a pose, with
// lens distortion, so that a rendered point lands on the pixel cv::projectPoints gives.

#include <map>
#include <memory>

#include "sar/camera/gl_projection.h"
#include "sar/camera/pinhole.h"
#include "sar/gfx/platform.h"
#include "sar/gfx/render_target.h"
#include "sar/gfx/renderer.h"
#include "sar/scene/scene.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar {

/// A camera or projector as seen by the renderer.
struct View {
  PinholeCamera intrinsics;
  Pose camera_from_workbench;  ///< OpenCV axes (x right, y down, z forward)
  ClipRange clip;
};

struct SceneRendererOptions {
  int samples = 4;                  ///< multisampling per pixel (clamped to the driver's maximum)
  double canvas_supersample = 1.5;  ///< distortion only: canvas resolution / output resolution
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<SceneRendererOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

class SceneRenderer {
 public:
  /// Needs the platform's context current; keeps GPU copies of the meshes it has drawn.
  explicit SceneRenderer(gfx::Platform& platform, SceneRendererOptions options = {});
  ~SceneRenderer();

  /// Draws and returns the final target (projector resolution), e.g. to show it in a window.
  gfx::RenderTarget& Draw(const Scene& scene, const View& view);
  /// Draws and reads back, top row first.
  Image Render(const Scene& scene, const View& view);
  /// Meshes with a GPU copy. A mesh is released once only this renderer holds it.
  size_t cached_meshes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar
