#pragma once
// GLSL sources from shaders/, embedded at build time.

namespace sar::shaders {
/// The source of shaders/<name> (e.g. "mesh.vert"), or nullptr if there is no such shader.
const char* Find(const char* name);
}  // namespace sar::shaders
