#include "sar/devices/devices.h"

#include <algorithm>
#include <chrono>
#include <optional>
#include <thread>

#include "sar/core/error.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"

namespace sar::devices {
namespace {

using Clock = std::chrono::steady_clock;

// The twin's depth sensor with a GL context of its own (made on the thread that creates it).
class SimDepthSource final : public FrameSource {
 public:
  SimDepthSource(const rig::Rig& rig, const DepthSourceOptions& o)
      : platform_(gfx::CreatePlatform()),
        sim_(rig, *platform_),
        pace_(o.pace_real_time),
        fps_(rig.depth.fps),
        start_(Clock::now()),
        first_(o.first_frame),
        index_(o.first_frame) {
    sim_.Play(o.script);
  }
  std::string Describe() const override { return "simulated depth sensor"; }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return false; }
  std::optional<DepthFrame> NextDepth() override {
    if (pace_) {
      // A real sensor does not wait for us: when a reader takes longer than a frame period, the
      // frames in between are gone.
      const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
      index_ = std::max<uint64_t>(index_, first_ + static_cast<uint64_t>(elapsed * fps_));
      const double due = static_cast<double>(index_ - first_) / fps_;
      std::this_thread::sleep_until(start_ +
                                    std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(due)));
    }
    const double t = static_cast<double>(index_) / fps_;
    platform_->MakeCurrent();
    return sim_.RenderDepth(t, index_++);
  }
  std::optional<ColorFrame> NextColor() override { return std::nullopt; }

 private:
  std::unique_ptr<gfx::Platform> platform_;
  sim::Simulator sim_;
  bool pace_;
  double fps_;
  Clock::time_point start_;
  uint64_t first_, index_;
};

// The twin's colour camera (projector dark) with a GL context of its own.
class SimCameraSource final : public FrameSource {
 public:
  explicit SimCameraSource(const rig::Rig& rig)
      : platform_(gfx::CreatePlatform()), sim_(rig, *platform_), fps_(rig.depth.fps) {}
  std::string Describe() const override { return "simulated camera"; }
  bool HasDepth() const override { return false; }
  bool HasColor() const override { return true; }
  std::optional<DepthFrame> NextDepth() override { return std::nullopt; }
  std::optional<ColorFrame> NextColor() override {
    platform_->MakeCurrent();
    const uint64_t i = index_++;
    return sim_.RenderCamera({}, static_cast<double>(i) / fps_, i).frame;
  }

 private:
  std::unique_ptr<gfx::Platform> platform_;
  sim::Simulator sim_;
  double fps_;
  uint64_t index_ = 0;
};

class SimBenchCamera final : public BenchCamera {
 public:
  SimBenchCamera(const rig::Rig& rig, gfx::Platform& platform, const rig::OperatorScript& script)
      : sim_(rig, platform) {
    sim_.Play(script);
  }
  Image Capture(const Image& projector_image, double t_s, uint64_t frame_index) override {
    return sim_.RenderCamera(projector_image, t_s, frame_index).frame.image;
  }

 private:
  sim::Simulator sim_;
};

// Any depth source, its frames corrected by the calibration's measured fixed error.
class CorrectedDepthSource final : public FrameSource {
 public:
  CorrectedDepthSource(std::unique_ptr<FrameSource> source, DepthCorrection correction)
      : source_(std::move(source)), correction_(std::move(correction)) {}
  std::string Describe() const override { return source_->Describe() + ", depth corrected by its calibration"; }
  bool HasDepth() const override { return source_->HasDepth(); }
  bool HasColor() const override { return source_->HasColor(); }
  std::optional<DepthFrame> NextDepth() override {
    std::optional<DepthFrame> f = source_->NextDepth();
    if (f) CorrectDepth(correction_, &*f);
    return f;
  }
  std::optional<ColorFrame> NextColor() override { return source_->NextColor(); }
  bool HasInfrared() const override { return source_->HasInfrared(); }
  std::optional<ColorFrame> NextInfrared() override { return source_->NextInfrared(); }

 private:
  std::unique_ptr<FrameSource> source_;
  DepthCorrection correction_;
};

std::unique_ptr<FrameSource> OpenUncorrected(const rig::Rig& rig, const DepthSourceOptions& options) {
  const std::string& driver = rig.depth.driver;
  if (driver == "sim") return std::make_unique<SimDepthSource>(rig, options);
  if (driver == "replay") return OpenReplay(rig.depth.uri);
  if (driver == "openni2") return OpenOpenNi2(rig.depth.uri);
  throw InputError({rig.source, 0, 0, "depth.driver"},
                   "unknown depth driver '" + driver + "' (sim, replay or openni2)");
}

}  // namespace

void CorrectDepth(const DepthCorrection& correction, DepthFrame* frame) {
  correction.Apply(&frame->depth_mm, frame->width, frame->height);
}

void CorrectDepth(const rig::Rig& rig, DepthFrame* frame) {
  if (rig.depth.correction) CorrectDepth(*rig.depth.correction, frame);
}

std::unique_ptr<FrameSource> OpenDepthSource(const rig::Rig& rig, const DepthSourceOptions& options) {
  std::unique_ptr<FrameSource> source = OpenUncorrected(rig, options);
  if (!rig.depth.correction) return source;
  return std::make_unique<CorrectedDepthSource>(std::move(source), *rig.depth.correction);
}

std::unique_ptr<FrameSource> OpenCameraSource(const rig::Rig& rig, std::vector<std::string>* refused) {
  const std::string& driver = rig.camera.driver;
  if (driver == "sim") return std::make_unique<SimCameraSource>(rig);
  if (driver == "opencv") {
    std::vector<std::string> problems;
    auto source = rig.camera.uri.empty()
                      ? OpenVideoCapture(rig.camera.index, rig.camera.intrinsics, rig.camera.controls, &problems)
                      : OpenVideoCapture(rig.camera.uri, rig.camera.intrinsics, rig.camera.controls, &problems);
    for (std::string& p : problems) p = rig.source + ": camera.controls." + p;
    if (refused) refused->insert(refused->end(), problems.begin(), problems.end());
    return source;
  }
  throw InputError({rig.source, 0, 0, "camera.driver"}, "unknown camera driver '" + driver + "' (sim or opencv)");
}

std::unique_ptr<BenchCamera> OpenBenchCamera(const rig::Rig& rig,
                                             gfx::Platform& platform,
                                             const rig::OperatorScript& script) {
  if (rig.camera.driver != "sim") return nullptr;
  return std::make_unique<SimBenchCamera>(rig, platform, script);
}

std::unique_ptr<gfx::Platform> OpenProjectorWindow(const rig::Rig& rig, const std::string& title) {
  gfx::PlatformOptions po;
  po.kind = gfx::PlatformKind::kWindow;
  po.monitor = rig.projector.monitor;
  po.window_width = rig.projector.intrinsics.width;
  po.window_height = rig.projector.intrinsics.height;
  po.title = title;
  std::unique_ptr<gfx::Platform> platform;
  try {
    platform = gfx::CreatePlatform(po);
  } catch (const InputError& e) {
    throw InputError({rig.source, 0, 0, "projector.monitor"}, e.message());
  }
  int w = 0, h = 0;
  platform->FramebufferSize(&w, &h);
  if (po.monitor >= 0 && (w != po.window_width || h != po.window_height)) {
    throw InputError({rig.source, 0, 0, "projector.width"},
                     "monitor " + std::to_string(po.monitor) + " shows " + std::to_string(w) + "x" + std::to_string(h) +
                         ", the rig's projector is " + std::to_string(po.window_width) + "x" +
                         std::to_string(po.window_height) +
                         ": images would be stretched onto it. Set the projector's mode to its native resolution, or "
                         "width and height to the monitor's (`sar rig init --list` shows the modes)");
  }
  return platform;
}

}  // namespace sar::devices
