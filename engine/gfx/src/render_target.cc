#include <algorithm>

#include "gfx_impl.h"
#include "gl_objects.h"
#include "sar/core/error.h"

namespace sar::gfx {

RenderTarget::RenderTarget(int width, int height, int samples, PixelFormat format) : impl_(std::make_unique<Impl>()) {
  SAR_CHECK_MSG(width > 0 && height > 0, "render target size " << width << "x" << height);
  GLint max_size = 0, max_samples = 1;
  gl::GetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
  gl::GetIntegerv(GL_MAX_SAMPLES, &max_samples);
  SAR_CHECK_MSG(width <= max_size && height <= max_size,
                "render target " << width << "x" << height << " exceeds the driver's " << max_size);
  Impl& t = *impl_;
  t.width = width;
  t.height = height;
  t.samples = std::clamp(samples, 1, std::max(1, max_samples));
  t.format = format;
  const GLenum internal_format = format == PixelFormat::kRgba32F ? GL_RGBA32F : GL_RGBA8;

  gl::CreateTextures(GL_TEXTURE_2D, 1, &t.color_texture);
  gl::TextureStorage2D(t.color_texture, 1, internal_format, width, height);
  gl::TextureParameteri(t.color_texture, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  gl::TextureParameteri(t.color_texture, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  gl::TextureParameteri(t.color_texture, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_BORDER);
  gl::TextureParameteri(t.color_texture, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_BORDER);
  const float black[4] = {0, 0, 0, 1};
  gl::TextureParameterfv(t.color_texture, GL_TEXTURE_BORDER_COLOR, black);
  gl::CreateFramebuffers(1, &t.fbo);
  gl::NamedFramebufferTexture(t.fbo, GL_COLOR_ATTACHMENT0, t.color_texture, 0);
  gl::CreateRenderbuffers(1, &t.depth);
  gl::NamedRenderbufferStorage(t.depth, GL_DEPTH_COMPONENT24, width, height);
  gl::NamedFramebufferRenderbuffer(t.fbo, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, t.depth);
  SAR_CHECK(gl::CheckNamedFramebufferStatus(t.fbo, GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE);

  if (t.samples > 1) {
    gl::CreateRenderbuffers(1, &t.msaa_color);
    gl::NamedRenderbufferStorageMultisample(t.msaa_color, t.samples, internal_format, width, height);
    gl::CreateRenderbuffers(1, &t.msaa_depth);
    gl::NamedRenderbufferStorageMultisample(t.msaa_depth, t.samples, GL_DEPTH_COMPONENT24, width, height);
    gl::CreateFramebuffers(1, &t.msaa_fbo);
    gl::NamedFramebufferRenderbuffer(t.msaa_fbo, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, t.msaa_color);
    gl::NamedFramebufferRenderbuffer(t.msaa_fbo, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, t.msaa_depth);
    SAR_CHECK(gl::CheckNamedFramebufferStatus(t.msaa_fbo, GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE);
  }
  internal::CheckGl("RenderTarget");
}

RenderTarget::~RenderTarget() {
  if (!impl_) return;
  Impl& t = *impl_;
  const GLuint fbos[] = {t.fbo, t.msaa_fbo};
  const GLuint rbs[] = {t.depth, t.msaa_color, t.msaa_depth};
  gl::DeleteFramebuffers(2, fbos);
  gl::DeleteRenderbuffers(3, rbs);
  gl::DeleteTextures(1, &t.color_texture);
}

RenderTarget::RenderTarget(RenderTarget&&) noexcept = default;
RenderTarget& RenderTarget::operator=(RenderTarget&&) noexcept = default;
int RenderTarget::width() const { return impl_->width; }
int RenderTarget::height() const { return impl_->height; }
int RenderTarget::samples() const { return impl_->samples; }

void RenderTarget::BeginDraw(const Eigen::Vector4f& c) {
  gl::BindFramebuffer(GL_FRAMEBUFFER, impl_->draw_fbo());
  gl::Viewport(0, 0, impl_->width, impl_->height);
  gl::ClearColor(c[0], c[1], c[2], c[3]);
  gl::ClearDepth(1.0);
  gl::Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
}

void RenderTarget::Resolve() {
  const Impl& t = *impl_;
  if (t.samples > 1) {
    gl::BlitNamedFramebuffer(
        t.msaa_fbo, t.fbo, 0, 0, t.width, t.height, 0, 0, t.width, t.height, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  }
}

namespace {

// Reads the single-sample framebuffer, `channels` values of T per pixel, and flips the rows: GL
// rows run bottom-up, images here are top row first.
template <class T>
std::vector<T> ReadRows(const RenderTarget::Impl& t, GLenum format, GLenum type, int channels) {
  const size_t row = static_cast<size_t>(t.width) * channels;
  std::vector<T> bottom_up(row * t.height), out(row * t.height);
  gl::BindFramebuffer(GL_READ_FRAMEBUFFER, t.fbo);
  gl::PixelStorei(GL_PACK_ALIGNMENT, 1);
  gl::ReadPixels(0, 0, t.width, t.height, format, type, bottom_up.data());
  internal::CheckGl("RenderTarget read-back");
  for (int y = 0; y < t.height; ++y) {
    std::copy_n(&bottom_up[static_cast<size_t>(t.height - 1 - y) * row], row, &out[y * row]);
  }
  return out;
}

}  // namespace

Image RenderTarget::Read() {
  Resolve();
  Image img;
  img.width = impl_->width;
  img.height = impl_->height;
  img.rgba = ReadRows<uint8_t>(*impl_, GL_RGBA, GL_UNSIGNED_BYTE, 4);
  return img;
}

std::vector<float> RenderTarget::ReadFloats() {
  SAR_CHECK_MSG(impl_->format == PixelFormat::kRgba32F, "ReadFloats needs a kRgba32F target");
  Resolve();
  return ReadRows<float>(*impl_, GL_RGBA, GL_FLOAT, 4);
}

std::vector<float> RenderTarget::ReadDepth() {
  SAR_CHECK_MSG(impl_->samples == 1, "ReadDepth needs a single-sample target");
  return ReadRows<float>(*impl_, GL_DEPTH_COMPONENT, GL_FLOAT, 1);
}

void RenderTarget::Upload(const Image& image) {
  const Impl& t = *impl_;
  SAR_CHECK_MSG(image.width == t.width && image.height == t.height && t.format == PixelFormat::kRgba8,
                "upload of " << image.width << "x" << image.height << " into " << t.width << "x" << t.height);
  // GL rows run bottom-up.
  const size_t row = static_cast<size_t>(t.width) * 4;
  std::vector<uint8_t> bottom_up(image.rgba.size());
  for (int y = 0; y < t.height; ++y) std::copy_n(&image.rgba[y * row], row, &bottom_up[(t.height - 1 - y) * row]);
  gl::PixelStorei(GL_UNPACK_ALIGNMENT, 1);
  gl::TextureSubImage2D(t.color_texture, 0, 0, 0, t.width, t.height, GL_RGBA, GL_UNSIGNED_BYTE, bottom_up.data());
  if (t.samples > 1) {  // keep the multisampled buffer in step, so a later Resolve keeps the image
    gl::BlitNamedFramebuffer(
        t.fbo, t.msaa_fbo, 0, 0, t.width, t.height, 0, 0, t.width, t.height, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  }
  internal::CheckGl("RenderTarget::Upload");
}

void RenderTarget::BlitToWindow(int width, int height) {
  Resolve();
  gl::BlitNamedFramebuffer(
      impl_->fbo, 0, 0, 0, impl_->width, impl_->height, 0, 0, width, height, GL_COLOR_BUFFER_BIT, GL_LINEAR);
}

}  // namespace sar::gfx
