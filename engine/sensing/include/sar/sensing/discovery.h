#pragma once
// The cameras and depth sensors plugged into this machine, as `sar rig init` lists them: what a
// rig file's `camera.index` and `depth.uri` name.

#include <string>
#include <vector>

#include "sar/camera/pinhole.h"

namespace sar {

/// A V4L2 video capture device (/dev/videoN): OpenCV's `cv::VideoCapture(N, cv::CAP_V4L2)`,
/// the rig's `camera: {driver: opencv, index: N}`.
struct CameraInfo {
  int index = 0;     ///< N of /dev/videoN
  std::string path;  ///< /dev/videoN
  std::string name;  ///< the driver's card name, e.g. "HD Pro Webcam C920"
  std::string bus;   ///< e.g. "usb-0000:00:14.0-1": stable across reboots, unlike N
  struct Mode {
    std::string format;  ///< fourcc, e.g. "YUYV", "MJPG"
    int width = 0, height = 0;
  };
  std::vector<Mode> modes;  ///< discrete frame sizes the device offers
};
/// Every video capture node of /dev/video*; metadata-only nodes (a UVC camera's second node) are
/// left out. Empty, with the reason in `why_none`, when there is none.
std::vector<CameraInfo> ListCameras(std::string* why_none = nullptr);

/// An OpenNI2 depth sensor (Asus Xtion, Kinect v1 with the freenect driver, ...): the rig's
/// `depth: {driver: openni2, uri: ...}`.
struct DepthSensorInfo {
  std::string uri;  ///< OpenNI2's device URI
  std::string name, vendor;
  PinholeCamera intrinsics;  ///< the depth stream's default mode, from the device's fields of view
  double fps = 0;
};
/// Every OpenNI2 device; empty, with the reason in `why_none`, when there is none or OpenNI2
/// does not start.
std::vector<DepthSensorInfo> ListDepthSensors(std::string* why_none = nullptr);

}  // namespace sar
