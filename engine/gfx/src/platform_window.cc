// GLFW: a window, or fullscreen on a chosen monitor (the real projector output).
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <cstdlib>
#include <string>

#include "platform_impl.h"
#include "sar/core/error.h"

namespace sar::gfx::internal {

std::string g_last_glfw_error;  // GLFW reports errors through a callback without context

namespace {

class WindowPlatform final : public Platform {
 public:
  explicit WindowPlatform(const PlatformOptions& o) : Platform(PlatformKind::kWindow) {
    glfwSetErrorCallback([](int, const char* msg) { g_last_glfw_error = msg; });
    if (!glfwInit()) {
      throw InputError(
          {"", 0, 0, "--platform"},
          "no display for a window (" + g_last_glfw_error + "); run headless with --platform egl, or set DISPLAY");
    }
    GLFWmonitor* monitor = nullptr;
    int w = o.window_width, h = o.window_height;
    if (o.monitor >= 0) {
      int count = 0;
      GLFWmonitor** monitors = glfwGetMonitors(&count);
      if (o.monitor >= count) {
        glfwTerminate();
        throw InputError(
            {"", 0, 0, "--monitor"},
            "monitor " + std::to_string(o.monitor) + " does not exist (" + std::to_string(count) + " connected)");
      }
      monitor = monitors[o.monitor];
      const GLFWvidmode* mode = glfwGetVideoMode(monitor);
      w = mode->width;
      h = mode->height;
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 4);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 5);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_VISIBLE, o.visible ? GLFW_TRUE : GLFW_FALSE);
    glfwWindowHint(GLFW_SAMPLES, 0);  // multisampling happens in offscreen targets
    // Its context through EGL, as the headless platform's: a process that draws with both (the
    // twin's camera looking at what the window shows) switches between them on one thread, which
    // Mesa refuses between a GLX and an EGL context. The native API where EGL is not offered.
    glfwWindowHint(GLFW_CONTEXT_CREATION_API, GLFW_EGL_CONTEXT_API);
    window_ = glfwCreateWindow(w, h, o.title.c_str(), monitor, nullptr);
    if (!window_) {
      glfwWindowHint(GLFW_CONTEXT_CREATION_API, GLFW_NATIVE_CONTEXT_API);
      window_ = glfwCreateWindow(w, h, o.title.c_str(), monitor, nullptr);
    }
    if (!window_) {
      glfwTerminate();
      throw InputError({"", 0, 0, "--platform"}, "cannot open an OpenGL 4.5 window: " + g_last_glfw_error);
    }
    // The quit key: Esc or Q asks the window to close (programs see it as ShouldClose).
    glfwSetKeyCallback(window_, [](GLFWwindow* window, int key, int, int action, int) {
      if (action == GLFW_PRESS && (key == GLFW_KEY_ESCAPE || key == GLFW_KEY_Q))
        glfwSetWindowShouldClose(window, GLFW_TRUE);
    });
    InitGl();
    glfwSwapInterval(1);
  }
  ~WindowPlatform() override {
    glfwDestroyWindow(window_);
    glfwTerminate();
  }
  bool HasWindow() const override { return true; }
  void FramebufferSize(int* w, int* h) const override { glfwGetFramebufferSize(window_, w, h); }
  void SwapBuffers() override { glfwSwapBuffers(window_); }
  void PollEvents() override { glfwPollEvents(); }
  bool ShouldClose() const override { return glfwWindowShouldClose(window_); }

 protected:
  void MakeCurrentImpl() override { glfwMakeContextCurrent(window_); }
  GetProc ProcLoader() const override {
    return [](const char* name) { return reinterpret_cast<void*>(glfwGetProcAddress(name)); };
  }

 private:
  GLFWwindow* window_ = nullptr;
};

}  // namespace

std::unique_ptr<Platform> CreateWindowPlatform(const PlatformOptions& options) {
  return std::make_unique<WindowPlatform>(options);
}

}  // namespace sar::gfx::internal

namespace sar::gfx {

std::vector<MonitorInfo> ListMonitors(std::string* why_none) {
  std::vector<MonitorInfo> out;
  auto none = [&](const std::string& why) {
    if (why_none) *why_none = why;
    return out;
  };
  if (!std::getenv("DISPLAY") && !std::getenv("WAYLAND_DISPLAY")) {
    return none("no display (neither DISPLAY nor WAYLAND_DISPLAY is set): run it in the bench's desktop session");
  }
  internal::g_last_glfw_error.clear();
  glfwSetErrorCallback([](int, const char* msg) { internal::g_last_glfw_error = msg; });
  if (!glfwInit()) return none("the window system did not start: " + internal::g_last_glfw_error);
  int count = 0;
  GLFWmonitor** monitors = glfwGetMonitors(&count);
  GLFWmonitor* primary = glfwGetPrimaryMonitor();
  for (int i = 0; i < count; ++i) {
    MonitorInfo m;
    m.index = i;
    const char* name = glfwGetMonitorName(monitors[i]);
    m.name = name ? name : "";
    if (const GLFWvidmode* mode = glfwGetVideoMode(monitors[i])) {
      m.width = mode->width, m.height = mode->height, m.refresh_hz = mode->refreshRate;
    }
    glfwGetMonitorPos(monitors[i], &m.x, &m.y);
    glfwGetMonitorPhysicalSize(monitors[i], &m.width_mm, &m.height_mm);
    m.primary = monitors[i] == primary;
    out.push_back(m);
  }
  glfwTerminate();
  if (out.empty()) return none("the window system reports no monitor");
  return out;
}

}  // namespace sar::gfx
