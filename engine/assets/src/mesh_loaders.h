#pragma once
#include "sar/assets/mesh.h"

namespace sar::internal {
Mesh LoadGltf(const std::string& path);
Mesh LoadWithAssimp(const std::string& path);
Mesh LoadPly(const std::string& path);
}  // namespace sar::internal
