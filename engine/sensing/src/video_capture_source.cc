// Live colour frames from a camera through OpenCV's VideoCapture (V4L2 on Linux).
#include <chrono>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "sar/core/error.h"
#include "sar/sensing/frames.h"

namespace sar {
namespace {

class VideoCaptureSource final : public FrameSource {
 public:
  VideoCaptureSource(int index, const PinholeCamera& k) : index_(index), intrinsics_(k) {
    if (!cap_.open(index, cv::CAP_V4L2) || !cap_.isOpened()) {
      throw InputError({"", 0, 0, "camera.index"},
                       "no camera at index " + std::to_string(index) +
                           " (is it plugged in? `ls /dev/video*`), or use camera.driver: sim in the rig file");
    }
    if (k.width > 0) {
      cap_.set(cv::CAP_PROP_FRAME_WIDTH, k.width);
      cap_.set(cv::CAP_PROP_FRAME_HEIGHT, k.height);
    }
    cap_.set(cv::CAP_PROP_AUTO_EXPOSURE, 1);  // manual: calibration needs a fixed exposure
    start_ = std::chrono::steady_clock::now();
  }
  std::string Describe() const override { return "camera " + std::to_string(index_) + " (OpenCV VideoCapture)"; }
  bool HasDepth() const override { return false; }
  bool HasColor() const override { return true; }
  std::optional<DepthFrame> NextDepth() override { return std::nullopt; }

  std::optional<ColorFrame> NextColor() override {
    cv::Mat bgr;
    if (!cap_.read(bgr) || bgr.empty()) return std::nullopt;
    if (intrinsics_.width > 0 && (bgr.cols != intrinsics_.width || bgr.rows != intrinsics_.height)) {
      throw InputError({"", 0, 0, "camera.width"},
                       "the camera delivers " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                           ", not the calibrated size");
    }
    cv::Mat rgba;
    cv::cvtColor(bgr, rgba, cv::COLOR_BGR2RGBA);
    ColorFrame f;
    f.index = count_++;
    f.timestamp_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    f.intrinsics = intrinsics_;
    f.image = Image(rgba.cols, rgba.rows);
    std::memcpy(f.image.rgba.data(), rgba.data, f.image.rgba.size());
    return f;
  }

 private:
  int index_;
  PinholeCamera intrinsics_;
  cv::VideoCapture cap_;
  uint64_t count_ = 0;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

std::unique_ptr<FrameSource> OpenVideoCapture(int index, const PinholeCamera& k) {
  return std::make_unique<VideoCaptureSource>(index, k);
}

}  // namespace sar
