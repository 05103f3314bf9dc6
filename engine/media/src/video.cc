#include "sar/media/video.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "sar/core/error.h"

namespace sar::media {
namespace {

cv::VideoCapture OpenCapture(const std::string& path, VideoInfo* info) {
  if (!std::filesystem::is_regular_file(path)) throw InputError({path, 0, 0, ""}, "video file not found");
  cv::VideoCapture cap(path, cv::CAP_FFMPEG);
  if (!cap.isOpened()) {
    throw InputError({path, 0, 0, ""},
                     "the video decoder (FFmpeg) cannot open this file: is it a video in a common format "
                     "(MP4/H.264, AVI/MJPEG, WebM)?");
  }
  info->path = path;
  info->width = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
  info->height = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
  info->fps = cap.get(cv::CAP_PROP_FPS);
  info->frame_count = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_COUNT));
  if (!(info->fps > 0 && info->fps < 1000)) {
    throw InputError({path, 0, 0, ""}, "the video has no usable frame rate (" + std::to_string(info->fps) + ")");
  }
  if (info->frame_count <= 0 || info->width <= 0 || info->height <= 0) {
    throw InputError({path, 0, 0, ""}, "the video has no frames");
  }
  // Some containers report one frame too many; make sure the last one decodes.
  cv::Mat probe;
  for (int tries = 0; tries < 3 && info->frame_count > 0; ++tries) {
    cap.set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(info->frame_count - 1));
    if (cap.read(probe) && !probe.empty()) break;
    --info->frame_count;
  }
  if (info->frame_count <= 0) throw InputError({path, 0, 0, ""}, "no frame of the video can be decoded");
  cap.set(cv::CAP_PROP_POS_FRAMES, 0);
  info->duration_s = static_cast<double>(info->frame_count) / info->fps;
  return cap;
}

Image ToImage(const cv::Mat& bgr) {
  Image img(bgr.cols, bgr.rows);
  cv::Mat rgba(bgr.rows, bgr.cols, CV_8UC4, img.rgba.data());
  if (bgr.channels() == 3) {
    cv::cvtColor(bgr, rgba, cv::COLOR_BGR2RGBA);
  } else if (bgr.channels() == 1) {
    cv::cvtColor(bgr, rgba, cv::COLOR_GRAY2RGBA);
  } else {
    cv::cvtColor(bgr, rgba, cv::COLOR_BGRA2RGBA);
  }
  return img;
}

}  // namespace

VideoInfo ProbeVideo(const std::string& path) {
  VideoInfo info;
  OpenCapture(path, &info);
  return info;
}

struct VideoPlayer::Impl {
  VideoInfo info;
  int ahead = 6;
  cv::VideoCapture cap;         // decoder thread only
  int64_t next_in_decoder = 0;  // index the next read() returns (decoder thread only)

  mutable std::mutex mutex;
  std::condition_variable wake_decoder, frame_ready;
  std::map<int64_t, Image> frames;  // decoded, near the last request
  int64_t wanted = 0;               // the last requested index
  int64_t last_returned = -1;
  int64_t decoded = 0, seeks = 0;
  bool stop = false;
  std::string error;  // a decode failure, reported to the caller
  std::thread thread;

  // The first index in [wanted, wanted + ahead] that is not decoded yet, or -1.
  int64_t NextToDecode() const {
    const int64_t end = std::min(info.frame_count - 1, wanted + ahead);
    for (int64_t i = wanted; i <= end; ++i) {
      if (!frames.count(i)) return i;
    }
    return -1;
  }

  void Run() {
    std::unique_lock lock(mutex);
    while (!stop) {
      const int64_t index = NextToDecode();
      if (index < 0) {
        wake_decoder.wait(lock);
        continue;
      }
      lock.unlock();
      // Decode forward when the frame is close ahead; seek otherwise. OpenCV's FFmpeg backend
      // seeks to the keyframe before the target and decodes up to it, so the result is exact.
      bool sought = false;
      if (index < next_in_decoder || index > next_in_decoder + 2 * ahead) {
        cap.set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(index));
        next_in_decoder = static_cast<int64_t>(std::llround(cap.get(cv::CAP_PROP_POS_FRAMES)));
        sought = true;
      }
      cv::Mat bgr;
      bool ok = true;
      while (ok && next_in_decoder < index) ok = cap.grab() && (++next_in_decoder, true);
      ok = ok && cap.read(bgr) && !bgr.empty();
      Image img;
      if (ok) img = ToImage(bgr);
      lock.lock();
      if (sought) ++seeks;
      if (!ok) {
        error = "cannot decode frame " + std::to_string(index);
        frames[index] = Image();  // placeholder so the waiter wakes; reported as an error
      } else {
        ++decoded;
        frames[index] = std::move(img);
      }
      next_in_decoder = index + 1;
      // Keep one frame behind the request (a paused clip re-asks for it); drop the rest.
      for (auto it = frames.begin(); it != frames.end();) {
        it = (it->first < wanted - 1 || it->first > wanted + 2 * ahead) ? frames.erase(it) : std::next(it);
      }
      frame_ready.notify_all();
    }
  }
};

VideoPlayer::VideoPlayer(const std::string& path, int ahead) : impl_(std::make_unique<Impl>()) {
  SAR_CHECK_MSG(ahead >= 1 && ahead <= 256, "ahead " << ahead);
  impl_->ahead = ahead;
  impl_->cap = OpenCapture(path, &impl_->info);
  impl_->thread = std::thread([this] { impl_->Run(); });
}

VideoPlayer::~VideoPlayer() {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stop = true;
  }
  impl_->wake_decoder.notify_all();
  impl_->thread.join();
}

const VideoInfo& VideoPlayer::info() const { return impl_->info; }

Image VideoPlayer::FrameAt(double t_s) {
  Impl& p = *impl_;
  const int64_t index = FrameIndexAt(t_s, p.info.fps, p.info.frame_count);
  std::unique_lock lock(p.mutex);
  p.wanted = index;
  p.wake_decoder.notify_all();
  p.frame_ready.wait(lock, [&] { return p.frames.count(index) > 0; });
  const Image& img = p.frames[index];
  if (img.empty()) throw InputError({p.info.path, 0, 0, ""}, p.error);
  p.last_returned = index;
  return img;
}

bool VideoPlayer::TryFrameAt(double t_s, Image* frame) {
  Impl& p = *impl_;
  const int64_t index = FrameIndexAt(t_s, p.info.fps, p.info.frame_count);
  std::lock_guard lock(p.mutex);
  if (p.wanted != index) {
    p.wanted = index;
    p.wake_decoder.notify_all();
  }
  auto it = p.frames.find(index);
  if (it == p.frames.end() || it->second.empty()) return false;
  *frame = it->second;
  p.last_returned = index;
  return true;
}

int64_t VideoPlayer::last_index() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->last_returned;
}
int64_t VideoPlayer::decoded_frames() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->decoded;
}
int64_t VideoPlayer::seeks() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->seeks;
}

}  // namespace sar::media
