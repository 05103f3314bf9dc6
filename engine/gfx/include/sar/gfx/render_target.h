#pragma once
// An offscreen render target: a multisampled colour + depth buffer, resolved on demand into a
// single-sample texture that can be read back or sampled by a later pass.
// All gfx objects belong to the context that was current when they were made; use them with
// that context current.

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "sar/assets/image.h"

namespace sar::gfx {

enum class PixelFormat {
  kRgba8,    ///< colour images
  kRgba32F,  ///< geometry buffers (positions, normals), read with ReadFloats
};

class RenderTarget {
 public:
  /// `samples` is clamped to what the driver offers (llvmpipe: 4); 1 means no multisampling.
  RenderTarget(int width, int height, int samples = 4, PixelFormat format = PixelFormat::kRgba8);
  ~RenderTarget();
  RenderTarget(RenderTarget&&) noexcept;
  RenderTarget& operator=(RenderTarget&&) noexcept;

  int width() const;
  int height() const;
  int samples() const;

  /// Binds for drawing (viewport = whole target) and clears colour and depth.
  void BeginDraw(const Eigen::Vector4f& clear_rgba = {0, 0, 0, 1});
  /// Resolves the multisampled buffer into the texture (after drawing, before reading).
  void Resolve();
  /// Resolves and reads back, top row first. Waits for the GPU.
  Image Read();
  /// kRgba32F targets: resolves and reads 4 floats per pixel, top row first.
  std::vector<float> ReadFloats();
  /// Single-sample targets: the depth buffer, window depth 0..1 (1 = nothing drawn), top row
  /// first. Eye depth: z = 2 f n / (f + n - (2 d - 1)(f - n)) for the clip range (n, f) used.
  std::vector<float> ReadDepth();
  /// Replaces the (resolved) contents with an image of the target's size, top row first: for
  /// showing a finished picture, e.g. a calibration pattern, with BlitToWindow.
  void Upload(const Image& image);
  /// Resolves and copies to the window's default framebuffer, scaled to `width` x `height`.
  void BlitToWindow(int width, int height);

  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace sar::gfx
