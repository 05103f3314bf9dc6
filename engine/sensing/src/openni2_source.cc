// Live depth from an Asus Xtion / Kinect v1 through OpenNI2 (Debian's libopenni2).
#include <OpenNI.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "sar/core/error.h"
#include "sar/sensing/discovery.h"
#include "sar/sensing/frames.h"

namespace sar {
namespace {

// OpenNI gives fields of view; a pinhole with the principal point at the centre.
PinholeCamera IntrinsicsOf(openni::VideoStream& stream) {
  const openni::VideoMode mode = stream.getVideoMode();
  PinholeCamera k;
  k.width = mode.getResolutionX();
  k.height = mode.getResolutionY();
  k.fx = k.width / (2 * std::tan(stream.getHorizontalFieldOfView() / 2));
  k.fy = k.height / (2 * std::tan(stream.getVerticalFieldOfView() / 2));
  k.cx = (k.width - 1) / 2.0;
  k.cy = (k.height - 1) / 2.0;
  return k;
}

[[noreturn]] void Fail(const std::string& what) { throw InputError({"", 0, 0, "depth.driver"}, what); }

class OpenNi2Source final : public FrameSource {
 public:
  explicit OpenNi2Source(const std::string& uri) {
    if (openni::OpenNI::initialize() != openni::STATUS_OK) {
      Fail(std::string("OpenNI2 did not start: ") + openni::OpenNI::getExtendedError());
    }
    openni::Array<openni::DeviceInfo> devices;
    openni::OpenNI::enumerateDevices(&devices);
    if (devices.getSize() == 0) {
      openni::OpenNI::shutdown();
      Fail(
          "no OpenNI2 device found: plug in the Xtion/Kinect (USB 2, powered), check `lsusb`, "
          "or use depth.driver: sim or replay in the rig file");
    }
    if (device_.open(uri.empty() ? openni::ANY_DEVICE : uri.c_str()) != openni::STATUS_OK) {
      openni::OpenNI::shutdown();
      Fail("cannot open OpenNI2 device '" + uri + "': " + openni::OpenNI::getExtendedError());
    }
    if (stream_.create(device_, openni::SENSOR_DEPTH) != openni::STATUS_OK || stream_.start() != openni::STATUS_OK) {
      Fail(std::string("cannot start the depth stream: ") + openni::OpenNI::getExtendedError());
    }
    intrinsics_ = IntrinsicsOf(stream_);
    description_ = std::string("OpenNI2 ") + device_.getDeviceInfo().getName();
  }
  ~OpenNi2Source() override {
    if (ir_.isValid()) {
      ir_.stop();
      ir_.destroy();
    }
    stream_.stop();
    stream_.destroy();
    device_.close();
    openni::OpenNI::shutdown();
  }
  std::string Describe() const override { return description_; }
  bool HasDepth() const override { return true; }
  bool HasColor() const override { return false; }
  std::optional<ColorFrame> NextColor() override { return std::nullopt; }

  // The infrared stream, opened on first use. PrimeSense sensors give IR or depth from the one
  // IR camera, not always both at once: reading one stops the other.
  bool HasInfrared() const override { return true; }
  std::optional<ColorFrame> NextInfrared() override {
    if (!ir_.isValid()) {
      if (ir_.create(device_, openni::SENSOR_IR) != openni::STATUS_OK) {
        Fail(std::string("this sensor gives no infrared stream: ") + openni::OpenNI::getExtendedError());
      }
      // The depth image's resolution, so that the IR pixels are the depth's.
      const openni::Array<openni::VideoMode>& modes = ir_.getSensorInfo().getSupportedVideoModes();
      for (int i = 0; i < modes.getSize(); ++i) {
        if (modes[i].getResolutionX() == intrinsics_.width && modes[i].getResolutionY() == intrinsics_.height &&
            (modes[i].getPixelFormat() == openni::PIXEL_FORMAT_GRAY16 ||
             modes[i].getPixelFormat() == openni::PIXEL_FORMAT_GRAY8)) {
          ir_.setVideoMode(modes[i]);
          break;
        }
      }
    }
    if (depth_running_) stream_.stop(), depth_running_ = false;
    if (!ir_running_) {
      if (ir_.start() != openni::STATUS_OK)
        Fail(std::string("cannot start the IR stream: ") + openni::OpenNI::getExtendedError());
      ir_running_ = true;
    }
    openni::VideoStream* streams[] = {&ir_};
    int ready = -1;
    if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, 500) != openni::STATUS_OK) return std::nullopt;
    openni::VideoFrameRef ref;
    if (ir_.readFrame(&ref) != openni::STATUS_OK || !ref.isValid()) return std::nullopt;
    const int w = ref.getWidth(), h = ref.getHeight();
    const bool wide = ref.getVideoMode().getPixelFormat() == openni::PIXEL_FORMAT_GRAY16;
    const auto* src = static_cast<const uint8_t*>(ref.getData());
    std::vector<uint16_t> v(static_cast<size_t>(w) * h);
    for (int y = 0; y < h; ++y) {
      const uint8_t* row = src + static_cast<size_t>(y) * ref.getStrideInBytes();
      for (int x = 0; x < w; ++x) {
        uint16_t value = row[x];
        if (wide) std::memcpy(&value, row + 2 * x, 2);
        v[static_cast<size_t>(y) * w + x] = value;
      }
    }
    // 10-bit IR to 8 bits, scaled by the frame's 99th percentile: a flood-lit board fills the range.
    std::vector<uint16_t> sorted = v;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() * 99 / 100), sorted.end());
    const double top = std::max<double>(1, sorted[sorted.size() * 99 / 100]);
    ColorFrame f;
    f.index = static_cast<uint64_t>(ref.getFrameIndex());
    f.timestamp_s = ref.getTimestamp() * 1e-6;
    f.intrinsics =
        w == intrinsics_.width ? intrinsics_ : intrinsics_.Scaled(static_cast<double>(w) / intrinsics_.width);
    f.image = Image(w, h);
    for (size_t i = 0; i < v.size(); ++i) {
      const auto g = static_cast<uint8_t>(std::min(255.0, 255.0 * v[i] / top));
      uint8_t* d = &f.image.rgba[i * 4];
      d[0] = d[1] = d[2] = g;
      d[3] = 255;
    }
    return f;
  }

  std::optional<DepthFrame> NextDepth() override {
    if (ir_running_) ir_.stop(), ir_running_ = false;
    if (!depth_running_) {
      if (stream_.start() != openni::STATUS_OK)
        Fail(std::string("cannot restart the depth stream: ") + openni::OpenNI::getExtendedError());
      depth_running_ = true;
    }
    openni::VideoStream* streams[] = {&stream_};
    int ready = -1;
    // Wait at most two frame periods: a sensor that stops delivering frames must not block.
    if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, 66) != openni::STATUS_OK) return std::nullopt;
    openni::VideoFrameRef ref;
    if (stream_.readFrame(&ref) != openni::STATUS_OK || !ref.isValid()) return std::nullopt;
    DepthFrame f;
    f.index = static_cast<uint64_t>(ref.getFrameIndex());
    f.timestamp_s = ref.getTimestamp() * 1e-6;
    f.intrinsics = intrinsics_;
    f.width = ref.getWidth();
    f.height = ref.getHeight();
    f.depth_mm.resize(static_cast<size_t>(f.width) * f.height);
    const auto* src = static_cast<const uint8_t*>(ref.getData());
    for (int y = 0; y < f.height; ++y) {
      std::memcpy(&f.depth_mm[static_cast<size_t>(y) * f.width],
                  src + static_cast<size_t>(y) * ref.getStrideInBytes(),
                  static_cast<size_t>(f.width) * 2);
    }
    return f;
  }

 private:
  openni::Device device_;
  openni::VideoStream stream_, ir_;
  bool depth_running_ = true, ir_running_ = false;
  PinholeCamera intrinsics_;
  std::string description_;
};

}  // namespace

std::unique_ptr<FrameSource> OpenOpenNi2(const std::string& uri) { return std::make_unique<OpenNi2Source>(uri); }

}  // namespace sar

namespace sar {

std::vector<DepthSensorInfo> ListDepthSensors(std::string* why_none) {
  std::vector<DepthSensorInfo> out;
  if (openni::OpenNI::initialize() != openni::STATUS_OK) {
    if (why_none) *why_none = std::string("OpenNI2 did not start: ") + openni::OpenNI::getExtendedError();
    return out;
  }
  openni::Array<openni::DeviceInfo> devices;
  openni::OpenNI::enumerateDevices(&devices);
  for (int i = 0; i < devices.getSize(); ++i) {
    DepthSensorInfo s;
    s.uri = devices[i].getUri();
    s.name = devices[i].getName();
    s.vendor = devices[i].getVendor();
    openni::Device device;
    if (device.open(s.uri.c_str()) == openni::STATUS_OK) {
      openni::VideoStream stream;
      if (stream.create(device, openni::SENSOR_DEPTH) == openni::STATUS_OK) {
        s.intrinsics = IntrinsicsOf(stream);
        s.fps = stream.getVideoMode().getFps();
        stream.destroy();
      }
      device.close();
    }
    out.push_back(s);
  }
  openni::OpenNI::shutdown();
  if (out.empty() && why_none) *why_none = "no OpenNI2 device found (plugged in, powered, seen by `lsusb`?)";
  return out;
}

}  // namespace sar
