#include <algorithm>
#include <cmath>

#include "sar/core/error.h"
#include "sar/media/video.h"

namespace sar::media {

int64_t FrameIndexAt(double t_s, double fps, int64_t frame_count) {
  SAR_CHECK_MSG(fps > 0 && frame_count > 0, "fps " << fps << ", frame_count " << frame_count);
  if (!(t_s > 0)) return 0;  // also NaN
  // The small epsilon: t = i / fps computed in floating point must give frame i, not i - 1.
  const double i = std::floor(t_s * fps + 1e-6);
  return std::clamp<int64_t>(static_cast<int64_t>(std::min(i, 9e15)), 0, frame_count - 1);
}

Playback::Playback(double duration_s, double in_s, double out_s, bool loop) : loop_(loop) {
  SAR_CHECK_MSG(duration_s > 0, "duration " << duration_s);
  in_ = std::clamp(in_s, 0.0, duration_s);
  out_ = out_s < 0 ? duration_s : std::clamp(out_s, in_, duration_s);
  anchor_media_ = in_;
}

double Playback::MediaTime(double now_s) const {
  if (!playing_) return anchor_media_;
  const double t = anchor_media_ + (now_s - anchor_now_);
  const double len = out_ - in_;
  if (t < out_ || len <= 0) return std::min(t, out_);
  if (!loop_) return out_;
  return in_ + std::fmod(t - in_, len);
}

bool Playback::playing(double now_s) const {
  return playing_ && (loop_ || anchor_media_ + (now_s - anchor_now_) < out_);
}

void Playback::Play(double now_s) {
  anchor_media_ = MediaTime(now_s);
  if (!loop_ && anchor_media_ >= out_) anchor_media_ = in_;  // play at the end starts again
  anchor_now_ = now_s;
  playing_ = true;
}

void Playback::Pause(double now_s) {
  anchor_media_ = MediaTime(now_s);
  anchor_now_ = now_s;
  playing_ = false;
}

void Playback::TogglePlay(double now_s) {
  if (playing(now_s)) {
    Pause(now_s);
  } else {
    Play(now_s);
  }
}

void Playback::Seek(double media_s, double now_s) {
  anchor_media_ = std::clamp(media_s, in_, out_);
  anchor_now_ = now_s;
}

void Playback::SeekFraction(double fraction, double now_s) {
  Seek(in_ + std::clamp(fraction, 0.0, 1.0) * (out_ - in_), now_s);
}

double Playback::Fraction(double now_s) const { return out_ > in_ ? (MediaTime(now_s) - in_) / (out_ - in_) : 0.0; }

}  // namespace sar::media
