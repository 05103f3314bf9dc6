// Live colour frames from a camera through OpenCV's VideoCapture (V4L2 on Linux).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "sar/core/error.h"
#include "sar/sensing/frames.h"

namespace sar {
namespace {

class VideoCaptureSource final : public FrameSource {
 public:
  VideoCaptureSource(int index,
                     const PinholeCamera& k,
                     const std::vector<std::pair<std::string, double>>& controls,
                     std::vector<std::string>* refused)
      : index_(index), intrinsics_(k) {
    OpenDevice(controls, refused);
  }
  // A file, an image sequence or a stream: FFmpeg's backend, or OpenCV's for image sequences.
  VideoCaptureSource(const std::string& uri,
                     const PinholeCamera& k,
                     const std::vector<std::pair<std::string, double>>& controls,
                     std::vector<std::string>* refused)
      : uri_(uri), intrinsics_(k) {
    const bool sequence = uri.find('%') != std::string::npos;
    if (!cap_.open(uri, sequence ? cv::CAP_IMAGES : cv::CAP_FFMPEG) || !cap_.isOpened()) {
      throw InputError({uri, 0, 0, "camera.uri"},
                       sequence ? "no image sequence here (the first frame must exist, numbered from 0 or 1)"
                                : "cannot open this video or stream");
    }
    if (refused) {
      for (const auto& control : controls) refused->push_back(control.first + ": not set on a recording or stream");
    }
    start_ = std::chrono::steady_clock::now();
  }
  std::string Describe() const override {
    return (uri_.empty() ? "camera " + std::to_string(index_) : uri_) + " (OpenCV VideoCapture)";
  }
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
  // The device at index_ (V4L2), its size and controls set.
  void OpenDevice(const std::vector<std::pair<std::string, double>>& controls, std::vector<std::string>* refused) {
    const int index = index_;
    const PinholeCamera& k = intrinsics_;
    if (!cap_.open(index, cv::CAP_V4L2) || !cap_.isOpened()) {
      throw InputError({"", 0, 0, "camera.index"},
                       "no camera at index " + std::to_string(index) +
                           " (is it plugged in? `ls /dev/video*`), or use camera.driver: sim in the rig file");
    }
    if (k.width > 0) {
      cap_.set(cv::CAP_PROP_FRAME_WIDTH, k.width);
      cap_.set(cv::CAP_PROP_FRAME_HEIGHT, k.height);
    }
    // Manual exposure unless the rig asks otherwise: calibration needs a fixed exposure. V4L2
    // takes 1 for manual and 3 for automatic ("aperture priority").
    bool auto_exposure_given = false;
    for (const auto& [name, value] : controls) auto_exposure_given |= name == "auto_exposure";
    if (!auto_exposure_given) cap_.set(cv::CAP_PROP_AUTO_EXPOSURE, 1);
    static const std::map<std::string, int> kProps = {{"auto_exposure", cv::CAP_PROP_AUTO_EXPOSURE},
                                                      {"exposure", cv::CAP_PROP_EXPOSURE},
                                                      {"gain", cv::CAP_PROP_GAIN},
                                                      {"autofocus", cv::CAP_PROP_AUTOFOCUS},
                                                      {"focus", cv::CAP_PROP_FOCUS},
                                                      {"auto_white_balance", cv::CAP_PROP_AUTO_WB},
                                                      {"white_balance", cv::CAP_PROP_WB_TEMPERATURE}};
    for (const auto& [name, asked] : controls) {
      const auto prop = kProps.find(name);
      if (prop == kProps.end()) {
        if (refused) refused->push_back(name + ": not a camera control this driver knows");
        continue;
      }
      const double value = name == "auto_exposure" ? (asked != 0 ? 3 : 1) : asked;
      std::ostringstream why;
      if (!cap_.set(prop->second, value)) {
        why << name << ": the device refused " << asked;
      } else if (const double got = cap_.get(prop->second); std::abs(got - value) > 1e-6 * std::max(1.0, value)) {
        why << name << ": asked " << asked << ", the device reports " << got;
      }
      if (refused && !why.str().empty()) refused->push_back(why.str());
    }
    start_ = std::chrono::steady_clock::now();
  }

  int index_ = -1;
  std::string uri_;
  PinholeCamera intrinsics_;
  cv::VideoCapture cap_;
  uint64_t count_ = 0;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

std::unique_ptr<FrameSource> OpenVideoCapture(int index,
                                              const PinholeCamera& k,
                                              const std::vector<std::pair<std::string, double>>& controls,
                                              std::vector<std::string>* refused) {
  return std::make_unique<VideoCaptureSource>(index, k, controls, refused);
}

std::unique_ptr<FrameSource> OpenVideoCapture(const std::string& uri,
                                              const PinholeCamera& k,
                                              const std::vector<std::pair<std::string, double>>& controls,
                                              std::vector<std::string>* refused) {
  return std::make_unique<VideoCaptureSource>(uri, k, controls, refused);
}

}  // namespace sar
