#pragma once
// A starter rig file for a real bench (`sar rig init`): the devices found on this machine, and
// placeholders for what only calibration can tell (optics and poses), so that the file loads and
// `sar calibrate` can run on it at once.

#include <string>
#include <vector>

#include "sar/camera/pinhole.h"

namespace sar::rig {

struct StarterRig {
  // The projector: a monitor of the window system, fullscreen at its current mode.
  int monitor = 1;
  int projector_width = 1920, projector_height = 1080;
  // The colour camera: /dev/videoN through OpenCV, at one of its modes.
  int camera_index = 0;
  int camera_width = 1280, camera_height = 720;
  // The depth sensor: an OpenNI2 URI ("" = the first device) and its intrinsics as the device
  // states them (the default: an Asus Xtion / Kinect v1 at 640 x 480).
  std::string depth_uri;
  PinholeCamera depth_intrinsics = DefaultDepthIntrinsics();
  double depth_fps = 30;
  /// One comment per device, written above its section: what was found, or why it is a
  /// placeholder ("no OpenNI2 device found ...").
  std::string projector_note, camera_note, depth_note;

  static PinholeCamera DefaultDepthIntrinsics();
};

/// The rig file's text: commented YAML that rig::LoadRig reads as it is. Optics and poses are
/// placeholders marked as such; `sar calibrate run` and `sar calibrate depth` measure them.
std::string StarterRigYaml(const StarterRig& starter);

}  // namespace sar::rig
