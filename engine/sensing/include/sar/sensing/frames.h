#pragma once
// Sensor frames with timestamps, as every source (simulator, replay, live device) delivers them.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sar/assets/image.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"

namespace sar {

/// A depth image like OpenNI's PIXEL_FORMAT_DEPTH_1_MM: z along the optical axis in millimetres,
/// 0 where the sensor has no reading.
struct DepthFrame {
  uint64_t index = 0;
  double timestamp_s = 0;
  PinholeCamera intrinsics;  ///< the sensor's, pixels
  int width = 0, height = 0;
  std::vector<uint16_t> depth_mm;

  uint16_t at(int x, int y) const { return depth_mm[static_cast<size_t>(y) * width + x]; }
};

struct ColorFrame {
  uint64_t index = 0;
  double timestamp_s = 0;
  PinholeCamera intrinsics;
  Image image;
};

/// An organised point cloud in the sensor frame (OpenCV axes, metres); NaN where no reading.
struct PointCloud {
  double timestamp_s = 0;
  int width = 0, height = 0;
  std::vector<Eigen::Vector3f> points;
};

/// Unprojects every valid depth pixel through the intrinsics (distortion removed).
PointCloud ToPointCloud(const DepthFrame& frame);

/// Whether the reading at (x, y) is a flying pixel: fewer than `neighbours` of its 8 neighbours
/// read within `near_m_at_1m` x z² (z in metres; the sensor's resolution falls as z²) of it.
/// Where a structured-light sensor's matching window straddles a depth jump it reads a depth
/// between the two sides (Mallick, Das and Majumdar 2014); such a reading stands alone. A pixel
/// with no reading is not flying.
bool IsFlyingPixel(const DepthFrame& frame, int x, int y, int neighbours, double near_m_at_1m);

/// The frames of a still scene pooled into one: each pixel the mean of its readings, a sensor's
/// noise (and its disparity steps, dithered by that noise) cut by the root of their count. A
/// pixel that reads in fewer than half of them reads nothing; one whose readings spread over more
/// than `max_spread_mm` (something moved: a hand) reads as the newest frame does. The newest
/// frame's index and time. No frames, or frames of other sizes, are a caller's error (CheckError).
DepthFrame StillDepth(const std::vector<const DepthFrame*>& frames, int max_spread_mm = 15);

/// One interface for every sensor source. Next*() returns the next frame, or nothing when the
/// source has none now (a live device that stopped) or has ended (a replay).
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual std::string Describe() const = 0;
  virtual bool HasDepth() const = 0;
  virtual bool HasColor() const = 0;
  virtual std::optional<DepthFrame> NextDepth() = 0;
  virtual std::optional<ColorFrame> NextColor() = 0;
  /// A depth sensor's infrared image (its pattern projector covered, or an IR flood light): grey,
  /// in the depth image's pixels and intrinsics. What `sar calibrate depth` finds the board in.
  virtual bool HasInfrared() const { return false; }
  virtual std::optional<ColorFrame> NextInfrared() { return std::nullopt; }
};

/// Records frames to a folder: depth/NNNNNN.png (16-bit, millimetres), color/NNNNNN.png,
/// ir/NNNNNN.png (the depth sensor's infrared, grey) and recording.yml (intrinsics and
/// timestamps; OpenCV FileStorage), written atomically on Close().
class Recorder {
 public:
  explicit Recorder(std::string folder);
  ~Recorder();  ///< closes
  void Write(const DepthFrame& frame);
  void Write(const ColorFrame& frame);
  void WriteInfrared(const ColorFrame& frame);  ///< its intrinsics: the depth sensor's
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Where the colour camera sits on the depth sensor (depth_from_camera), kept beside a recording
/// as color_offset.yaml (the recording itself holds only intrinsics and timestamps). `sar scan
/// --record` writes it; a replay reads it.
void SaveColorOffset(const std::string& folder, const Pose& depth_from_camera);
/// nullopt when the folder has no color_offset.yaml; InputError naming the file when it is bad.
std::optional<Pose> LoadColorOffset(const std::string& folder);

/// Where each pass of a scan starts in a recording (the count of depth frames before it; the first
/// is 0), kept beside it as passes.yaml. `sar scan --passes N --record` writes it; a replay reads it.
void SavePassStarts(const std::string& folder, const std::vector<uint64_t>& starts);
/// {0} when the folder has no passes.yaml; InputError naming the file when it is bad.
std::vector<uint64_t> LoadPassStarts(const std::string& folder);

/// Replays a recording bit-exact, in recorded order. InputError naming the file on anything
/// missing or inconsistent.
std::unique_ptr<FrameSource> OpenReplay(const std::string& folder);

/// A live Asus Xtion / Kinect v1 through OpenNI2 ("" = the first device). Without one, an
/// InputError: "no OpenNI2 device found ...".
std::unique_ptr<FrameSource> OpenOpenNi2(const std::string& uri);

/// A live colour camera through OpenCV's VideoCapture. Without one, an InputError. `controls`
/// (rig::CameraDevice::controls: auto_exposure, exposure, gain, autofocus, focus,
/// auto_white_balance, white_balance) are set in order after the capture size; without
/// auto_exposure the exposure is manual, as calibration needs. What the device refuses, or sets
/// to another value than asked, is appended to `refused` ("exposure: asked 156, the device
/// reports 150"); the camera opens all the same.
std::unique_ptr<FrameSource> OpenVideoCapture(int index,
                                              const PinholeCamera& intrinsics,
                                              const std::vector<std::pair<std::string, double>>& controls = {},
                                              std::vector<std::string>* refused = nullptr);
/// The same from a video file, an image sequence (`%06d` in the name: OpenCV's image-sequence
/// backend) or a stream URL (FFmpeg's). A recording has no controls: each given is refused.
std::unique_ptr<FrameSource> OpenVideoCapture(const std::string& uri,
                                              const PinholeCamera& intrinsics,
                                              const std::vector<std::pair<std::string, double>>& controls = {},
                                              std::vector<std::string>* refused = nullptr);

}  // namespace sar
