#include "sar/rig/starter.h"

#include <sstream>

namespace sar::rig {
namespace {

// A comment block: every line of `text` prefixed with "# ".
std::string Comment(const std::string& text, const std::string& indent = "") {
  if (text.empty()) return "";
  std::ostringstream os;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) os << indent << "# " << line << "\n";
  return os.str();
}

// Placeholder intrinsics: a principal point at the image centre, and a focal length from a
// typical field of view; calibration replaces them.
void Optics(std::ostringstream& os, int w, int h, double f_per_width, const char* why) {
  os << "  width: " << w << "\n  height: " << h << "\n";
  os << "  fx: " << f_per_width * w << "      # placeholder (" << why << "): sar calibrate run measures it\n";
  os << "  fy: " << f_per_width * w << "\n";
  os << "  cx: " << (w - 1) / 2.0 << "\n  cy: " << (h - 1) / 2.0 << "\n";
}

}  // namespace

PinholeCamera StarterRig::DefaultDepthIntrinsics() {
  PinholeCamera k;
  k.width = 640, k.height = 480;
  k.fx = k.fy = 570.3;  // 58 degrees across: the Xtion's and Kinect v1's stated field of view
  k.cx = 319.5, k.cy = 239.5;
  return k;
}

std::string StarterRigYaml(const StarterRig& s) {
  std::ostringstream os;
  os << R"(# A real bench, as `sar rig init` found it. Reference: docs/rig.md; the whole way from here to a
# running session: docs/real-bench.md.
# Workbench frame: metres, z up, origin on the table, +y away from the operator. Calibration sets
# it from the first board pose (docs/calibration.md).
#
# Values marked "placeholder" are guesses so that this file loads: the optics and poses of the
# projector and the camera come from `sar calibrate run`, the depth sensor's pose from
# `sar calibrate depth`. When you have the calibration file, name it here:
#   calibration: calib/calibration.yml
version: 1

)";
  os << Comment(s.projector_note);
  os << "projector:\n  driver: window      # fullscreen on `monitor` (numbered from 0, as `sar rig init` lists them)\n";
  os << "  monitor: " << s.monitor << "\n";
  os << "  # width and height must be the monitor's mode: the patterns are drawn pixel for pixel\n";
  Optics(os, s.projector_width, s.projector_height, 1.5, "a throw ratio of 1.5");
  os << "  look_at: {eye: [0.0, -0.15, 1.1], target: [0.0, 0.3, 0.0], up: [0, 1, 0]}   # placeholder\n\n";

  os << Comment(s.camera_note);
  os << "camera:\n  driver: opencv      # cv::VideoCapture(index, CAP_V4L2): /dev/video<index>\n";
  os << "  index: " << s.camera_index << "\n";
  os << "  # fixed exposure, gain and focus for calibration, in the driver's units (docs/rig.md):\n";
  os << "  # controls: {auto_exposure: false, exposure: 156, gain: 0, autofocus: false, focus: 0}\n";
  Optics(os, s.camera_width, s.camera_height, 0.8, "a 64 degree field of view");
  os << "  look_at: {eye: [0.15, -0.15, 1.0], target: [0.0, 0.3, 0.0], up: [0, 1, 0]}  # placeholder\n\n";

  os << Comment(s.depth_note);
  os << "depth:\n  driver: openni2     # an Asus Xtion / Kinect v1 class sensor\n";
  os << "  uri: \"" << s.depth_uri << "\"             # \"\": the first OpenNI2 device\n";
  const PinholeCamera& k = s.depth_intrinsics;
  os << "  width: " << k.width << "\n  height: " << k.height << "\n";
  os << "  fx: " << k.fx << "       # from the device's fields of view; sar calibrate depth keeps them\n";
  os << "  fy: " << k.fy << "\n  cx: " << k.cx << "\n  cy: " << k.cy << "\n";
  os << "  fps: " << s.depth_fps << "\n";
  os << "  look_at: {eye: [0.0, 0.75, 1.0], target: [0.0, 0.1, 0.0], up: [0, -1, 0]}   # placeholder\n\n";

  os << R"(scene:
  # The calibration board you print: inner corners (columns x rows) and the square's side as
  # measured with calipers (docs/calibration.md, "Step by step on a real rig").
  chessboard:
    inner_corners: [9, 6]
    square_m: 0.03
    border_squares: 1

# Touch, per bench (docs/teaching.md, "Touch"): uncomment to change the defaults.
# touch:
#   min_points: 5      # points in a button's box for a touch; more for a noisier sensor
#   dwell_s: 0.25      # how long a finger rests on a button before it fires
)";
  return os.str();
}

}  // namespace sar::rig
