#pragma once
// Video clips on projected panels. A VideoPlayer decodes a file on its own thread (OpenCV's
// VideoCapture over FFmpeg) a few frames ahead of where it was last asked, and answers "the frame
// for media time t": frame index floor(t * fps), not merely the next one decoded, so a seek, a
// paused clip and a slow renderer all show the right picture. Playback holds the play / pause /
// seek / loop state on the session's clock.

#include <cstdint>
#include <memory>
#include <string>

#include "sar/assets/image.h"

namespace sar::media {

struct VideoInfo {
  std::string path;
  int width = 0, height = 0;
  double fps = 0;
  int64_t frame_count = 0;
  double duration_s = 0;  ///< frame_count / fps
};

/// Frame index shown at media time t (seconds): floor(t * fps), clamped to the clip.
int64_t FrameIndexAt(double t_s, double fps, int64_t frame_count);

/// Opens the file and reads its properties without starting a decoder: what `sar author check`
/// uses. InputError (naming the file) when the decoder cannot open it or it has no frames.
VideoInfo ProbeVideo(const std::string& path);

class VideoPlayer {
 public:
  /// Opens the file and starts the decoding thread. InputError as ProbeVideo.
  /// `ahead`: frames decoded beyond the last request (memory: ahead x width x height x 4 bytes).
  explicit VideoPlayer(const std::string& path, int ahead = 6);
  ~VideoPlayer();
  VideoPlayer(const VideoPlayer&) = delete;
  VideoPlayer& operator=(const VideoPlayer&) = delete;

  const VideoInfo& info() const;
  /// The frame for media time t; waits until it is decoded (previews, tests, offline rendering).
  Image FrameAt(double t_s);
  /// Never waits: the frame for t if it is decoded; otherwise asks for it and returns false,
  /// leaving `frame` as it was (a live session keeps showing the previous frame).
  bool TryFrameAt(double t_s, Image* frame);
  /// Index of the frame last returned (-1 before the first).
  int64_t last_index() const;
  /// Frames decoded since opening, and seeks the decoder made (for tests and benchmarks).
  int64_t decoded_frames() const;
  int64_t seeks() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Play / pause / seek / loop over a clip's in..out range, on an outside clock (seconds).
class Playback {
 public:
  /// `out_s` < 0 means the end of the clip. Times are clamped to [0, duration].
  Playback(double duration_s, double in_s = 0, double out_s = -1, bool loop = false);

  void Play(double now_s);
  void Pause(double now_s);
  void TogglePlay(double now_s);
  /// Seek to a media time (clamped to in..out) keeping the play state.
  void Seek(double media_s, double now_s);
  /// Seek to a fraction 0..1 of the in..out range.
  void SeekFraction(double fraction, double now_s);

  bool playing(double now_s) const;  ///< false once a clip without loop has reached its out point
  double MediaTime(double now_s) const;
  double Fraction(double now_s) const;  ///< 0..1 of in..out
  double in_s() const { return in_; }
  double out_s() const { return out_; }
  bool loop() const { return loop_; }

 private:
  double in_, out_;
  bool loop_;
  bool playing_ = false;
  double anchor_media_ = 0;  ///< media time at anchor_now_
  double anchor_now_ = 0;
};

}  // namespace sar::media
