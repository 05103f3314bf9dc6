#pragma once
// Draws meshes and lines from a camera or projector into a RenderTarget. GL-free interface:
// matrices come from sar::GlProjectionMatrix / GlViewMatrix (camera module), in double.

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/gfx/render_target.h"

namespace sar::gfx {

enum class Shading {
  kUnlit,      ///< flat colour x vertex colour x texture: projected light (the default)
  kLit,        ///< Lambert with a light at the eye, for previews
  kWireframe,  ///< every triangle edge
  kOutline,    ///< silhouette and feature edges only, hidden lines removed
};

/// What a draw writes into the target.
enum class Output {
  kColor,              ///< the shaded colour (RGBA8 or RGBA32F targets)
  kWorkbenchPosition,  ///< xyz in the workbench frame, metres, w = 1 (RGBA32F target, 1 sample)
  kWorkbenchNormal,    ///< unit normal n in the workbench frame as 0.5 + 0.5 n, w = 1 (RGBA8 is enough)
};

struct DrawStyle {
  Shading shading = Shading::kUnlit;
  Output output = Output::kColor;
  Eigen::Vector4f color = Eigen::Vector4f::Ones();  ///< multiplies the material colour
  bool use_vertex_colors = true;
  bool use_textures = true;
  float ambient = 0.3f;  ///< lit shading only, 0..1
};

/// A mesh uploaded to the GPU, with its feature edges for the outline mode.
class GpuMesh {
 public:
  /// `crease_deg`: edges whose faces meet at more than this angle are feature edges.
  explicit GpuMesh(const Mesh& mesh, float crease_deg = 30.0f);
  ~GpuMesh();
  GpuMesh(const GpuMesh&) = delete;
  GpuMesh& operator=(const GpuMesh&) = delete;
  size_t triangle_count() const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

class Renderer {
 public:
  Renderer();  ///< needs a current context (Platform::MakeCurrent)
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// GL view (eye_from_workbench) and projection matrices for the following draws.
  void SetCamera(const Eigen::Matrix4d& view, const Eigen::Matrix4d& projection);
  /// Draws into the target last begun with RenderTarget::BeginDraw.
  void Draw(const GpuMesh& mesh, const Eigen::Matrix4d& workbench_from_object, const DrawStyle& style);
  /// Line segments (pairs of points, workbench frame), depth-tested, one pixel wide.
  void DrawLines(const std::vector<Eigen::Vector3f>& segments, const Eigen::Vector4f& color);

  /// Lens distortion pass: fills `output` by sampling `canvas` at map (see sar::DistortionRemap;
  /// map has 2 floats per output pixel, canvas pixel coordinates in OpenCV's convention).
  void Remap(RenderTarget& canvas, const std::vector<float>& map, RenderTarget& output);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar::gfx
