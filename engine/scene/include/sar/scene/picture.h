#pragma once
// Pictures of a mesh for the files `sar outline` and `sar scan` write: from the front and above,
// the mesh filling the frame.
#include <string>

#include "sar/assets/mesh.h"
#include "sar/scene/scene_renderer.h"

namespace sar {

/// A 960 x 720 view of `bounds` from the front-right and above.
View PictureView(const Eigen::AlignedBox3f& bounds);

/// Renders `mesh` with `shading` (and `color` multiplying its colours) into a PNG at `path`.
void SaveMeshPicture(SceneRenderer& renderer,
                     const Mesh& mesh,
                     gfx::Shading shading,
                     const Eigen::Vector4f& color,
                     const View& view,
                     const std::string& path);

}  // namespace sar
