// Simulated-rig benchmark (issue #3): one 1280x1024 camera image (projector showing a full image,
// shadows, noise) and one 640x480 depth frame, still and of a moving scene on each depth profile,
// headless. Run: build/release/tests/sim_bench
#include <benchmark/benchmark.h>

#include <iostream>

#include "sar/sim/simulator.h"

namespace sar {
namespace {

// The default twin; `sharp`: its projector without defocus or black level, its camera without
// vignetting (docs/rig.md, "The projector's and the camera's light").
rig::Rig BenchRig(bool sharp) {
  rig::Rig rig = rig::LoadRig("sim");
  if (sharp) rig.projector.aperture_m = rig.projector.black_level = rig.camera.vignetting = 0;
  return rig;
}

struct Fixture {
  explicit Fixture(bool sharp = false) : rig(BenchRig(sharp)), sim(rig, *platform) { Draw(); }
  std::unique_ptr<gfx::Platform> platform = gfx::CreatePlatform();
  rig::Rig rig;
  sim::Simulator sim;
  Image projector{rig.projector.intrinsics.width, rig.projector.intrinsics.height};
  void Draw() {
    for (int y = 0; y < projector.height; ++y)
      for (int x = 0; x < projector.width; ++x) {
        uint8_t* p = projector.at(x, y);
        p[0] = p[1] = p[2] = ((x / 32 + y / 32) % 2) ? 255 : 40;
        p[3] = 255;
      }
  }
};

void CameraImage(benchmark::State& state) {
  Fixture f;
  uint64_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.sim.RenderCamera(f.projector, 1.0, i++));
}

void CameraImageSharpOptics(benchmark::State& state) {
  Fixture f(true);
  uint64_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.sim.RenderCamera(f.projector, 1.0, i++));
}

void DepthFrame(benchmark::State& state) {
  Fixture f;
  uint64_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.sim.RenderDepth(1.0, i++));
}

// A depth frame of a scene that moves every frame (a hand, a part picked up): the sensor's true
// depth is rendered again each time. Argument: the depth profile, 0 basic, 1 structured_light, 2 tof.
void DepthFrameMoving(benchmark::State& state) {
  const char* profiles[] = {"basic", "structured_light", "tof"};
  const char* profile = profiles[state.range(0)];
  state.SetLabel(profile);
  Fixture f;
  f.rig.depth.ApplyProfile(profile);
  sim::Simulator sim(f.rig, *f.platform);
  const std::string part = f.rig.scene.parts.empty() ? "" : f.rig.scene.parts[0].name;
  const Pose start = f.rig.scene.parts.empty() ? Pose() : f.rig.scene.parts[0].workbench_from_object;
  uint64_t i = 0;
  for (auto _ : state) {
    if (!part.empty()) sim.SetPartPose(part, Pose(Eigen::Quaterniond::Identity(), {0.001 * (i % 10), 0, 0}) * start);
    benchmark::DoNotOptimize(sim.RenderDepth(1.0, i++));
  }
}

BENCHMARK(CameraImage)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(CameraImageSharpOptics)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(DepthFrame)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(DepthFrameMoving)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace sar

BENCHMARK_MAIN();
