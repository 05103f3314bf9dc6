#pragma once
// Internal: the platform constructors, each in its own file so that EGL, OSMesa and GLFW headers
// never meet (OSMesa's header pulls in GL/gl.h, which clashes with glcorearb.h).

#include <memory>

#include "sar/gfx/platform.h"

namespace sar::gfx::internal {
std::unique_ptr<Platform> CreateEglPlatform();
std::unique_ptr<Platform> CreateOsMesaPlatform();
std::unique_ptr<Platform> CreateWindowPlatform(const PlatformOptions& options);
}  // namespace sar::gfx::internal
