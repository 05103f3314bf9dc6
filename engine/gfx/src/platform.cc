#include "sar/gfx/platform.h"

#include <algorithm>
#include <atomic>
#include <sstream>

#include "gl_api.h"
#include "gl_load.h"
#include "gl_objects.h"
#include "platform_impl.h"
#include "sar/core/error.h"

namespace sar::gfx {
namespace {
// The GL table is global; it is reloaded when a context of another kind of platform becomes
// current (EGL's entry points are glvnd dispatch stubs, OSMesa's and GLX's are not
// interchangeable). Contexts of one kind share entry points, so two EGL contexts on two threads
// (a session's renderer and its simulated sensor) use one table without reloading it.
std::atomic<int> g_table_kind{-1};
}  // namespace

PlatformKind ParsePlatformKind(const std::string& name, const std::string& where) {
  if (name == "auto") return PlatformKind::kAuto;
  if (name == "egl") return PlatformKind::kEgl;
  if (name == "osmesa") return PlatformKind::kOsMesa;
  if (name == "window") return PlatformKind::kWindow;
  throw InputError({"", 0, 0, where}, "unknown platform '" + name + "' (choose auto, egl, osmesa or window)");
}

const char* PlatformKindName(PlatformKind kind) {
  switch (kind) {
    case PlatformKind::kAuto:
      return "auto";
    case PlatformKind::kEgl:
      return "egl";
    case PlatformKind::kOsMesa:
      return "osmesa";
    case PlatformKind::kWindow:
      return "window";
  }
  return "?";
}

void Platform::MakeCurrent() {
  MakeCurrentImpl();
  if (g_table_kind.load() != static_cast<int>(kind_)) {
    const auto missing = internal::LoadGlFunctions(ProcLoader());
    // A core 4.5 context must have every core entry point.
    if (!missing.empty()) {
      throw InputError({"", 0, 0, "--platform"},
                       std::string("the ") + PlatformKindName(kind_) + " OpenGL context lacks " +
                           std::to_string(missing.size()) + " core 4.5 functions, e.g. " + missing.front());
    }
    g_table_kind.store(static_cast<int>(kind_));
  }
}

void Platform::InitGl() {
  MakeCurrent();
  GLint major = 0, minor = 0;
  gl::GetIntegerv(GL_MAJOR_VERSION, &major);
  gl::GetIntegerv(GL_MINOR_VERSION, &minor);
  if (major * 10 + minor < 45) {
    throw InputError({"", 0, 0, "--platform"},
                     "OpenGL 4.5 is needed, the " + std::string(PlatformKindName(kind_)) + " platform gives " +
                         std::to_string(major) + "." + std::to_string(minor));
  }
}

std::string Platform::Describe() const {
  const_cast<Platform*>(this)->MakeCurrent();
  std::ostringstream os;
  os << PlatformKindName(kind_) << ": OpenGL " << reinterpret_cast<const char*>(gl::GetString(GL_VERSION)) << ", "
     << reinterpret_cast<const char*>(gl::GetString(GL_RENDERER));
  return os.str();
}

void Platform::Finish() {
  MakeCurrent();
  gl::Finish();
}

void Platform::FramebufferSize(int* width, int* height) const { *width = *height = 0; }

Image Platform::ReadWindow() {
  if (!HasWindow()) return {};
  MakeCurrent();
  int w = 0, h = 0;
  FramebufferSize(&w, &h);
  Image img(w, h);
  if (img.empty()) return img;
  gl::Finish();
  gl::BindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  gl::ReadBuffer(GL_BACK);
  gl::PixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<uint8_t> bottom_up(img.rgba.size());
  gl::ReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, bottom_up.data());
  internal::CheckGl("window read-back");
  const size_t row = static_cast<size_t>(w) * 4;
  for (int y = 0; y < h; ++y) {
    std::copy_n(&bottom_up[static_cast<size_t>(h - 1 - y) * row], row, &img.rgba[y * row]);
  }
  return img;
}

std::unique_ptr<Platform> CreatePlatform(const PlatformOptions& options) {
  switch (options.kind) {
    case PlatformKind::kEgl:
      return internal::CreateEglPlatform();
    case PlatformKind::kOsMesa:
      return internal::CreateOsMesaPlatform();
    case PlatformKind::kWindow:
      return internal::CreateWindowPlatform(options);
    case PlatformKind::kAuto:
      break;
  }
  try {
    return internal::CreateEglPlatform();
  } catch (const InputError& egl_error) {
    try {
      return internal::CreateOsMesaPlatform();
    } catch (const InputError& osmesa_error) {
      throw InputError({"", 0, 0, "--platform"},
                       std::string("no headless OpenGL 4.5 platform: ") + egl_error.what() + "; " +
                           osmesa_error.what() + ". Run ./setup.sh to install Mesa's EGL and OSMesa.");
    }
  }
}

}  // namespace sar::gfx
