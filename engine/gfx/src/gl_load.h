#pragma once
// Internal: fills the sar::gl table (generated gl_api.cc). No GL headers here, so platform code
// that includes <GL/osmesa.h> or <EGL/egl.h> can call it.

#include <string>
#include <vector>

namespace sar::gfx::internal {

using GetProcFn = void* (*)(const char* name);
/// Loads every core 4.5 entry point; returns the names that were not found.
std::vector<std::string> LoadGlFunctions(GetProcFn get_proc);

}  // namespace sar::gfx::internal
