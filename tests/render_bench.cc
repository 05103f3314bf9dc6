// Render benchmark (issue #2): one 1920x1080 projector frame of a 100k-triangle mesh on the
// headless platform, and the readback. Run: ./dev.sh bench  (or build/release/tests/render_bench)
#include <benchmark/benchmark.h>

#include <iostream>

#include "sar/assets/primitives.h"
#include "sar/scene/scene_renderer.h"

namespace sar {
namespace {

struct Fixture {
  std::unique_ptr<gfx::Platform> platform = gfx::CreatePlatform();
  std::unique_ptr<SceneRenderer> renderer = std::make_unique<SceneRenderer>(*platform);
  Scene scene;
  View view;

  explicit Fixture(gfx::Shading shading, bool distortion) {
    SceneObject o;
    // 2 * 224 * 224 - 2 * 224 = 99,904 triangles.
    o.mesh = std::make_shared<const Mesh>(MakeMesh({MakeUvSphere(0.08f, 224, 224)}));
    o.workbench_from_object = Pose::FromEulerXyz(0, 0, 0, {0, 0.15, 0.08});
    o.style.shading = shading;
    scene.objects.push_back(o);
    view.intrinsics.width = 1920;
    view.intrinsics.height = 1080;
    view.intrinsics.fx = view.intrinsics.fy = 2100;
    view.intrinsics.cx = 960;
    view.intrinsics.cy = 1060;
    if (distortion) view.intrinsics.distortion = {-0.05, 0.02, 0, 0, 0};
    view.camera_from_workbench = LookAt({0, -0.3, 1.0}, {0, 0.05, 0}, {0, 1, 0}).Inverse();
    renderer->Draw(scene, view).Read();  // warm up: uploads, remap, shader compilation
  }
};

void FrameTime(benchmark::State& state, gfx::Shading shading, bool distortion) {
  Fixture f(shading, distortion);
  for (auto _ : state) {
    f.renderer->Draw(f.scene, f.view);
    f.platform->Finish();  // wait for the GPU (llvmpipe renders on the CPU threads)
  }
  state.counters["triangles"] = static_cast<double>(f.scene.objects[0].mesh->TriangleCount());
}

void FrameAndReadback(benchmark::State& state) {
  Fixture f(gfx::Shading::kUnlit, false);
  for (auto _ : state) benchmark::DoNotOptimize(f.renderer->Draw(f.scene, f.view).Read());
}

void ReadbackOnly(benchmark::State& state) {
  Fixture f(gfx::Shading::kUnlit, false);
  gfx::RenderTarget& t = f.renderer->Draw(f.scene, f.view);
  for (auto _ : state) benchmark::DoNotOptimize(t.Read());
}

BENCHMARK_CAPTURE(FrameTime, unlit, gfx::Shading::kUnlit, false)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(FrameTime, lit, gfx::Shading::kLit, false)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(FrameTime, outline, gfx::Shading::kOutline, false)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(FrameTime, unlit_distorted, gfx::Shading::kUnlit, true)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(FrameAndReadback)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(ReadbackOnly)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace sar

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  {
    auto p = sar::gfx::CreatePlatform();
    std::cout << "platform: " << p->Describe() << "\n";
  }
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
