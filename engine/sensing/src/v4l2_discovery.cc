// The V4L2 capture devices of this machine (/dev/video*), read with the kernel's own ioctls: the
// names and frame sizes that OpenCV's VideoCapture does not list.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>

#include "sar/sensing/discovery.h"

namespace sar {
namespace {

int Ioctl(int fd, unsigned long request, void* arg) {
  int r = 0;
  do {
    r = ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

std::string FourCc(uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((f >> (8 * i)) & 0xff);
  return s;
}

std::string Text(const uint8_t* s, size_t n) {
  const auto* c = reinterpret_cast<const char*>(s);
  return {c, strnlen(c, n)};
}

}  // namespace

std::vector<CameraInfo> ListCameras(std::string* why_none) {
  std::vector<CameraInfo> out;
  std::error_code ec;
  std::vector<int> nodes;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("video", 0) != 0 || name.size() == 5) continue;
    const std::string digits = name.substr(5);
    if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) continue;
    nodes.push_back(std::stoi(digits));
  }
  std::sort(nodes.begin(), nodes.end());
  int unreadable = 0;
  for (int n : nodes) {
    CameraInfo c;
    c.index = n;
    c.path = "/dev/video" + std::to_string(n);
    const int fd = open(c.path.c_str(), O_RDWR | O_NONBLOCK);
    if (fd < 0) {
      ++unreadable;
      continue;
    }
    v4l2_capability cap{};
    if (Ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
      const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
      if (caps & V4L2_CAP_VIDEO_CAPTURE) {
        c.name = Text(cap.card, sizeof cap.card);
        c.bus = Text(cap.bus_info, sizeof cap.bus_info);
        v4l2_fmtdesc fmt{};
        fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        for (fmt.index = 0; Ioctl(fd, VIDIOC_ENUM_FMT, &fmt) == 0; ++fmt.index) {
          v4l2_frmsizeenum size{};
          size.pixel_format = fmt.pixelformat;
          for (size.index = 0; Ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &size) == 0; ++size.index) {
            if (size.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
              c.modes.push_back({FourCc(fmt.pixelformat),
                                 static_cast<int>(size.discrete.width),
                                 static_cast<int>(size.discrete.height)});
            } else {  // stepwise or continuous: its largest size
              c.modes.push_back({FourCc(fmt.pixelformat),
                                 static_cast<int>(size.stepwise.max_width),
                                 static_cast<int>(size.stepwise.max_height)});
              break;
            }
          }
        }
        out.push_back(c);
      }
    }
    close(fd);
  }
  if (out.empty() && why_none) {
    *why_none = nodes.empty() ? "no /dev/video* device (a USB camera plugged in? `v4l2-ctl --list-devices`)"
                              : std::to_string(nodes.size()) + " /dev/video* node(s), none a capture device" +
                                    (unreadable ? " that this user may open (add the user to group 'video')" : "");
  }
  return out;
}

}  // namespace sar
