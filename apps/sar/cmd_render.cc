// sar render: a scene, seen from a calibrated projector (or camera), to a PNG or onto the
// projector's screen.
#include <chrono>
#include <cmath>
#include <iostream>
#include <thread>

#include "commands.h"
#include "sar/assets/image.h"
#include "sar/camera/calibration_file.h"
#include "sar/core/error.h"
#include "sar/gfx/platform.h"
#include "sar/scene/scene.h"
#include "sar/scene/scene_renderer.h"

namespace sar::app {
namespace {

class RenderCommand final : public Command {
 public:
  explicit RenderCommand(CLI::App& app) {
    cli = app.add_subcommand("render", "Render a scene from a calibrated projector to a PNG (or to its screen)");
    cli->footer(
        "The scene file lists meshes at poses in the workbench frame (docs/scene.md); the calibration file is\n"
        "OpenCV FileStorage YAML with the device's intrinsics, distortion and pose (docs/projector_model.md).\n"
        "Example: sar render content/demo/scene.yaml --calibration content/demo/projector.yml --out out/p.png");
    cli->add_option("scene", scene_path_, "Scene file (YAML)")->required();
    cli->add_option("-c,--calibration", calibration_path_, "Calibration file with the device")->required();
    cli->add_option("-d,--device", device_, "Device in the calibration file to render from")->capture_default_str();
    cli->add_option("-o,--out", out_path_, "PNG to write (headless platforms)")->capture_default_str();
    cli->add_option("--width", width_, "Output width in pixels (intrinsics are scaled; keep the aspect ratio)");
    cli->add_option("--samples", samples_, "Multisamples per pixel")->capture_default_str();
    cli->add_option("--platform", platform_, "auto, egl, osmesa or window")->capture_default_str();
    cli->add_option("--monitor", monitor_, "With --platform window: fullscreen on this monitor (the projector)");
    cli->add_option("--show", show_seconds_, "With --platform window: seconds to show (0: until closed)")
        ->capture_default_str();
    cli->add_option("--near", near_, "Near clip plane, metres")->capture_default_str();
    cli->add_option("--far", far_, "Far clip plane, metres")->capture_default_str();
    cli->add_flag("--no-distortion", no_distortion_, "Ignore the lens distortion of the calibration");
  }

  int Run() override {
    const Scene scene = LoadScene(scene_path_);
    const DeviceCalibration device = LoadDeviceCalibration(calibration_path_, device_);
    View view;
    view.intrinsics = device.intrinsics;
    if (no_distortion_) view.intrinsics.distortion = {};
    if (width_ > 0) view.intrinsics = view.intrinsics.Scaled(static_cast<double>(width_) / view.intrinsics.width);
    view.camera_from_workbench = device.workbench_from_device.Inverse();
    view.clip = {near_, far_};
    if (!(near_ > 0 && far_ > near_)) throw InputError({"", 0, 0, "--near/--far"}, "need 0 < near < far");

    gfx::PlatformOptions po;
    po.kind = gfx::ParsePlatformKind(platform_);
    po.window_width = view.intrinsics.width;
    po.window_height = view.intrinsics.height;
    po.monitor = monitor_;
    po.title = "sar render: " + scene_path_;
    auto platform = gfx::CreatePlatform(po);
    SceneRendererOptions ro;
    ro.samples = samples_;
    SceneRenderer renderer(*platform, ro);

    const auto t0 = std::chrono::steady_clock::now();
    gfx::RenderTarget& target = renderer.Draw(scene, view);
    if (platform->HasWindow()) return Show(*platform, renderer, scene, view);
    const Image image = target.Read();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    SavePng(out_path_, image);
    std::cout << "rendered " << scene.objects.size() << " object(s) from '" << device_ << "' (" << image.width << "x"
              << image.height << ", " << platform->Describe() << ") in " << std::lround(ms) << " ms\nwrote "
              << out_path_ << "\n";
    return 0;
  }

 private:
  int Show(gfx::Platform& platform, SceneRenderer& renderer, const Scene& scene, const View& view) {
    int fw = 0, fh = 0;
    platform.FramebufferSize(&fw, &fh);
    if (fw != view.intrinsics.width || fh != view.intrinsics.height) {
      std::cerr << "sar: warning: the output is " << fw << "x" << fh << " but the calibration is for "
                << view.intrinsics.width << "x" << view.intrinsics.height
                << "; the image is scaled and will not land exactly\n";
    }
    const auto start = std::chrono::steady_clock::now();
    while (!platform.ShouldClose()) {
      renderer.Draw(scene, view).BlitToWindow(fw, fh);
      platform.SwapBuffers();
      platform.PollEvents();
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (show_seconds_ > 0 && elapsed >= show_seconds_) break;
    }
    return 0;
  }

  std::string scene_path_, calibration_path_, device_ = "projector", out_path_ = "out/render.png";
  std::string platform_ = "auto";
  int width_ = 0, samples_ = 4, monitor_ = -1;
  double show_seconds_ = 0, near_ = 0.1, far_ = 5.0;
  bool no_distortion_ = false;
};

}  // namespace

std::unique_ptr<Command> AddRenderCommand(CLI::App& app) { return std::make_unique<RenderCommand>(app); }

}  // namespace sar::app
