#pragma once
// Internal: the GL objects behind the public gfx classes.

#include <vector>

#include "gl_api.h"
#include "sar/gfx/render_target.h"
#include "sar/gfx/renderer.h"

namespace sar::gfx {

struct RenderTarget::Impl {
  int width = 0, height = 0, samples = 1;
  PixelFormat format = PixelFormat::kRgba8;
  GLuint msaa_fbo = 0, msaa_color = 0, msaa_depth = 0;  // samples > 1 only
  GLuint fbo = 0, color_texture = 0, depth = 0;         // single-sample (resolve target)
  GLuint draw_fbo() const { return samples > 1 ? msaa_fbo : fbo; }
};

struct GpuMesh::Impl {
  struct Part {
    GLuint vao = 0, vbo = 0, ibo = 0;
    GLsizei index_count = 0;
    Eigen::Vector4f base_color = Eigen::Vector4f::Ones();
    GLuint texture = 0;  // 0: none
    bool has_vertex_colors = false;
  };
  std::vector<Part> parts;
  std::vector<GLuint> textures;
  GLuint edge_vao = 0, edge_vbo = 0;
  GLsizei edge_vertex_count = 0;
  size_t triangles = 0;
};

}  // namespace sar::gfx
