#include "sar/scene/scene_renderer.h"

#include <Eigen/Geometry>

#include "sar/core/error.h"
#include "sar/core/options.h"

namespace sar {

const OptionTable<SceneRendererOptions>& SceneRendererOptions::Table() {
  using O = SceneRendererOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Add("samples", &O::samples, Range::AtLeast(1))
                                          .Add("canvas_supersample", &O::canvas_supersample, Range::Between(1, 4));
  return table;
}
bool SceneRendererOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void SceneRendererOptions::Check() const { Table().Check(*this); }

namespace {

bool SameIntrinsics(const PinholeCamera& a, const PinholeCamera& b) {
  const Distortion &da = a.distortion, &db = b.distortion;
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.skew == b.skew &&
         a.cx == b.cx && a.cy == b.cy && da.k1 == db.k1 && da.k2 == db.k2 && da.p1 == db.p1 && da.p2 == db.p2 &&
         da.k3 == db.k3;
}

}  // namespace

struct SceneRenderer::Impl {
  gfx::Platform& platform;
  SceneRendererOptions options;
  gfx::Renderer renderer;
  // GPU copies, each with its mesh kept alive so a cached pointer is never reused while cached.
  // A mesh that nobody else holds any more (a video frame's panel, a button's old state) is
  // released after the next draw, so per-frame meshes do not pile up on the GPU.
  struct Cached {
    std::shared_ptr<const Mesh> mesh;
    std::unique_ptr<gfx::GpuMesh> gpu;
  };
  std::map<const Mesh*, Cached> gpu_meshes;

  void ReleaseUnused() {
    for (auto it = gpu_meshes.begin(); it != gpu_meshes.end();) {
      it = it->second.mesh.use_count() == 1 ? gpu_meshes.erase(it) : std::next(it);
    }
  }
  // Targets and the distortion remap, rebuilt only when the intrinsics change.
  PinholeCamera target_intrinsics;
  std::unique_ptr<gfx::RenderTarget> canvas, output;
  DistortionRemap remap;

  Impl(gfx::Platform& p, const SceneRendererOptions& o) : platform(p), options(o) {}

  const gfx::GpuMesh& Gpu(const std::shared_ptr<const Mesh>& mesh) {
    Cached& slot = gpu_meshes[mesh.get()];
    if (!slot.gpu) {
      slot.gpu = std::make_unique<gfx::GpuMesh>(*mesh);
      slot.mesh = mesh;
    }
    return *slot.gpu;
  }

  void Prepare(const PinholeCamera& k) {
    if (output && SameIntrinsics(k, target_intrinsics)) return;
    target_intrinsics = k;
    if (k.distortion.IsZero()) {
      canvas.reset();
      output = std::make_unique<gfx::RenderTarget>(k.width, k.height, options.samples);
    } else {
      remap = BuildDistortionRemap(k, options.canvas_supersample);
      canvas = std::make_unique<gfx::RenderTarget>(remap.canvas.width, remap.canvas.height, options.samples);
      output = std::make_unique<gfx::RenderTarget>(k.width, k.height, 1);
    }
  }

  void DrawObjects(const Scene& scene, const PinholeCamera& k, const View& view) {
    renderer.SetCamera(GlViewMatrix(view.camera_from_workbench), GlProjectionMatrix(k, view.clip));
    for (const SceneObject& o : scene.objects) {
      if (!o.visible || !o.mesh) continue;
      Eigen::Matrix4d m = o.workbench_from_object.Matrix();
      m.topLeftCorner<3, 3>() *= o.scale;
      renderer.Draw(Gpu(o.mesh), m, o.style);
    }
  }
};

SceneRenderer::SceneRenderer(gfx::Platform& platform, SceneRendererOptions options)
    : impl_((options.Check(), platform.MakeCurrent(), std::make_unique<Impl>(platform, options))) {}

SceneRenderer::~SceneRenderer() = default;

gfx::RenderTarget& SceneRenderer::Draw(const Scene& scene, const View& view) {
  Impl& r = *impl_;
  view.intrinsics.Check();
  r.platform.MakeCurrent();
  r.Prepare(view.intrinsics);
  if (!r.canvas) {
    r.output->BeginDraw(scene.background);
    r.DrawObjects(scene, view.intrinsics, view);
    r.output->Resolve();
  } else {
    r.canvas->BeginDraw(scene.background);
    r.DrawObjects(scene, r.remap.canvas, view);
    r.renderer.Remap(*r.canvas, r.remap.map, *r.output);
  }
  r.ReleaseUnused();
  return *r.output;
}

size_t SceneRenderer::cached_meshes() const { return impl_->gpu_meshes.size(); }

Image SceneRenderer::Render(const Scene& scene, const View& view) { return Draw(scene, view).Read(); }

}  // namespace sar
