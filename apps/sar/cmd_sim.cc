// sar sim: look at the digital twin. Renders the camera view (with the projector showing an
// image), the depth view (colour-mapped) and a ground-truth overlay of a rig to PNGs.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "sar/assets/image.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/devices/devices.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sim/simulator.h"

namespace sar::app {
namespace {

double Ms(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class SimCommand final : public Command {
 public:
  explicit SimCommand(CLI::App& app) {
    cli = app.add_subcommand("sim", "Render what the simulated rig's camera and depth sensor see, with ground truth");
    cli->footer(
        "Writes DIR/camera.png, depth.png (colour-mapped), depth_mm.png (16-bit), projector.png and\n"
        "ground_truth.png (camera pixels lit by the projector, striped by projector column and row).");
    cli->add_option("--rig", rig_, "Rig file, or 'sim' for the embedded default")->capture_default_str();
    cli->add_option("-o,--out", out_, "Folder to write")->capture_default_str();
    cli->add_option("--time", time_, "Scene time, seconds (moves the scripted finger)")->capture_default_str();
    cli->add_option("--scene", scene_, "Scene the projector shows (rendered from the rig's projector)")
        ->capture_default_str();
    cli->add_option("--projector-image", projector_png_, "Or: a PNG of projector size to show");
    cli->add_option("--platform", platform_, "auto, egl or osmesa")->capture_default_str();
  }

  int Run() override {
    rig::Rig rig = devices::LoadCalibratedRig(rig_);
    auto platform = gfx::CreatePlatform({gfx::ParsePlatformKind(platform_)});
    Image projector;
    if (!projector_png_.empty()) {
      projector = LoadImage(projector_png_);
      if (projector.width != rig.projector.intrinsics.width || projector.height != rig.projector.intrinsics.height) {
        throw InputError({projector_png_, 0, 0, ""},
                         "image size must be the projector's (" + std::to_string(rig.projector.intrinsics.width) + "x" +
                             std::to_string(rig.projector.intrinsics.height) + ")");
      }
    } else {
      SceneRenderer renderer(*platform);
      projector = renderer.Render(LoadScene(scene_),
                                  {rig.projector.intrinsics, rig.projector.workbench_from_device.Inverse(), {}});
    }
    sim::Simulator sim(rig, *platform);
    auto t0 = std::chrono::steady_clock::now();
    const sim::CameraShot shot = sim.RenderCamera(projector, time_, 0);
    const double camera_ms = Ms(t0);
    t0 = std::chrono::steady_clock::now();
    const DepthFrame depth = sim.RenderDepth(time_, 0);
    const double depth_ms = Ms(t0);

    MakeFolder(out_, "--out");
    SavePng(out_ + "/projector.png", projector);
    SavePng(out_ + "/camera.png", shot.frame.image);
    cv::Mat d(depth.height, depth.width, CV_16UC1, const_cast<uint16_t*>(depth.depth_mm.data()));
    cv::imwrite(out_ + "/depth_mm.png", d);
    cv::Mat d8, colour;
    d.convertTo(d8, CV_8U, 255.0 / 1500.0);  // 0 .. 1.5 m
    cv::applyColorMap(d8, colour, cv::COLORMAP_TURBO);
    colour.setTo(cv::Scalar(0, 0, 0), d == 0);  // no reading: black
    cv::imwrite(out_ + "/depth.png", colour);
    Image gt = shot.frame.image;
    size_t lit = 0;
    for (size_t i = 0; i < shot.surface.size(); ++i) {
      uint8_t* p = &gt.rgba[i * 4];
      const float u = shot.projector_uv[2 * i], v = shot.projector_uv[2 * i + 1];
      if (std::isnan(u)) {
        p[0] /= 3, p[1] /= 3, p[2] /= 3;  // not lit by the projector: dimmed
        continue;
      }
      ++lit;
      p[0] = static_cast<int>(u) / 40 % 2 ? 255 : 60;
      p[1] = static_cast<int>(v) / 40 % 2 ? 255 : 60;
      p[2] = 40;
    }
    SavePng(out_ + "/ground_truth.png", gt);
    size_t valid = 0;
    for (uint16_t z : depth.depth_mm) valid += z != 0;
    std::cout << "camera " << shot.frame.image.width << "x" << shot.frame.image.height << " in "
              << std::lround(camera_ms) << " ms (" << 100 * lit / shot.surface.size()
              << " % of pixels lit by the projector), depth " << depth.width << "x" << depth.height << " in "
              << std::lround(depth_ms) << " ms (" << 100 * valid / depth.depth_mm.size() << " % valid)\nwrote " << out_
              << "/{camera,depth,depth_mm,projector,ground_truth}.png\n";
    return 0;
  }

 private:
  std::string rig_ = "sim", out_ = "out/sim", scene_ = SAR_CONTENT_DIR "/demo/scene.yaml", projector_png_;
  std::string platform_ = "auto";
  double time_ = 1.5;
};

}  // namespace

std::unique_ptr<Command> AddSimCommand(CLI::App& app) { return std::make_unique<SimCommand>(app); }

}  // namespace sar::app
