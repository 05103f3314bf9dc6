#pragma once
// GL platforms behind one interface. Nothing above gfx knows which one runs:
//  - egl:    EGL surfaceless (Mesa llvmpipe, or a GPU's EGL device); headless, the default
//  - osmesa: Mesa's off-screen renderer; headless fallback where EGL is missing
//  - window: a GLFW window, or fullscreen on a chosen monitor (the real projector output)
// Each gives an OpenGL 4.5 core context. Headless platforms render only into offscreen targets.

#include <memory>
#include <string>
#include <vector>

#include "sar/assets/image.h"

namespace sar::gfx {

enum class PlatformKind { kAuto, kEgl, kOsMesa, kWindow };

/// "auto", "egl", "osmesa", "window"; nullopt-like: throws InputError naming `where` if unknown.
PlatformKind ParsePlatformKind(const std::string& name, const std::string& where = "--platform");
const char* PlatformKindName(PlatformKind kind);

struct PlatformOptions {
  PlatformKind kind = PlatformKind::kAuto;  ///< auto: egl, then osmesa
  int window_width = 1280;                  ///< window size, pixels (ignored when fullscreen)
  int window_height = 800;
  int monitor = -1;  ///< fullscreen on this monitor index; -1: a window
  std::string title = "sar";
  bool visible = true;  ///< window platform only
};

class Platform {
 public:
  virtual ~Platform() = default;
  Platform(const Platform&) = delete;
  Platform& operator=(const Platform&) = delete;

  /// Makes this context current on the calling thread (and points the GL table at it).
  void MakeCurrent();
  PlatformKind kind() const { return kind_; }
  /// e.g. "egl: OpenGL 4.5 (Core Profile) Mesa 22.3.6, llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string Describe() const;
  /// Waits until every command sent so far has finished (for timing).
  void Finish();

  // Window platform only; headless platforms return false / do nothing.
  virtual bool HasWindow() const { return false; }
  virtual void FramebufferSize(int* width, int* height) const;
  virtual void SwapBuffers() {}
  virtual void PollEvents() {}
  virtual bool ShouldClose() const { return false; }
  /// What the next SwapBuffers puts on the screen: the window's back buffer as drawn, at the
  /// window's size, top row first (a simulated camera looking at the monitor sees this). Read it
  /// before swapping: after a swap the back buffer's content is undefined. Empty when headless.
  Image ReadWindow();

 protected:
  explicit Platform(PlatformKind kind) : kind_(kind) {}
  virtual void MakeCurrentImpl() = 0;
  using GetProc = void* (*)(const char*);
  virtual GetProc ProcLoader() const = 0;
  /// Call once from the subclass constructor after the context exists.
  void InitGl();

 private:
  PlatformKind kind_;
};

/// A monitor as the window system reports it: what `PlatformOptions::monitor` (and a rig's
/// `projector.monitor`) counts, from 0 in the window system's order.
struct MonitorInfo {
  int index = 0;
  std::string name;
  int width = 0, height = 0;  ///< the current video mode, pixels
  int refresh_hz = 0;
  int x = 0, y = 0;                 ///< position on the virtual desktop, pixels
  int width_mm = 0, height_mm = 0;  ///< physical size as reported (0: unknown; projectors often lie)
  bool primary = false;
};
/// The connected monitors; empty, with the reason in `why_none`, when there is no display (no
/// DISPLAY / WAYLAND_DISPLAY) or none is connected.
std::vector<MonitorInfo> ListMonitors(std::string* why_none = nullptr);

/// Creates the platform. Throws InputError with what to do when it is not available (no EGL,
/// no OSMesa library, no display for a window, monitor index out of range).
std::unique_ptr<Platform> CreatePlatform(const PlatformOptions& options = {});

}  // namespace sar::gfx
