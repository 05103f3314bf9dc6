// EGL surfaceless: Mesa's EGL_MESA_platform_surfaceless (llvmpipe without a GPU), falling back to
// the first EGL device (EGL_EXT_platform_device, e.g. an NVIDIA GPU without a display).
#define EGL_NO_X11
#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <string>

#include "platform_impl.h"
#include "sar/core/error.h"

namespace sar::gfx::internal {
namespace {

[[noreturn]] void Fail(const std::string& what) {
  throw InputError(
      {}, "EGL: " + what + " (EGL error 0x" + [] {
        char buf[16];
        snprintf(buf, sizeof buf, "%x", eglGetError());
        return std::string(buf);
      }() + ")");
}

EGLDisplay OpenDisplay() {
  auto get_platform_display =
      reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (!get_platform_display) return EGL_NO_DISPLAY;
  EGLDisplay d = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  EGLint major = 0, minor = 0;
  if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) return d;
  auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  if (!query_devices) return EGL_NO_DISPLAY;
  EGLDeviceEXT devices[8];
  EGLint count = 0;
  if (!query_devices(8, devices, &count)) return EGL_NO_DISPLAY;
  for (EGLint i = 0; i < count; ++i) {
    d = get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
    if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) return d;
  }
  return EGL_NO_DISPLAY;
}

class EglPlatform final : public Platform {
 public:
  EglPlatform() : Platform(PlatformKind::kEgl) {
    display_ = OpenDisplay();
    if (display_ == EGL_NO_DISPLAY) Fail("no surfaceless display or EGL device");
    if (!eglBindAPI(EGL_OPENGL_API)) Fail("desktop OpenGL is not supported");
    // Surfaceless displays offer pbuffer configs only (the default EGL_SURFACE_TYPE asks for
    // windows); without any, EGL_KHR_no_config_context lets the context go without one.
    const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_NONE};
    EGLConfig config = EGL_NO_CONFIG_KHR;
    EGLint n = 0;
    if (!eglChooseConfig(display_, config_attribs, &config, 1, &n) || n < 1) config = EGL_NO_CONFIG_KHR;
    const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                  4,
                                  EGL_CONTEXT_MINOR_VERSION,
                                  5,
                                  EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                  EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                  EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, ctx_attribs);
    if (context_ == EGL_NO_CONTEXT) Fail("cannot create an OpenGL 4.5 core context");
    InitGl();
  }
  ~EglPlatform() override {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
    // The display is left initialised: eglTerminate would invalidate other contexts on it.
  }

 protected:
  void MakeCurrentImpl() override {
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) Fail("eglMakeCurrent failed");
  }
  GetProc ProcLoader() const override {
    return [](const char* name) { return reinterpret_cast<void*>(eglGetProcAddress(name)); };
  }

 private:
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
};

}  // namespace

std::unique_ptr<Platform> CreateEglPlatform() { return std::make_unique<EglPlatform>(); }

}  // namespace sar::gfx::internal
