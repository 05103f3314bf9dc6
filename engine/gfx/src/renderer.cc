#include "sar/gfx/renderer.h"

#include <Eigen/LU>

#include "gfx_impl.h"
#include "gl_objects.h"
#include "sar/core/error.h"

namespace sar::gfx {

struct Renderer::Impl {
  internal::Program mesh{"mesh.vert", "mesh.frag"};
  internal::Program remap{"fullscreen.vert", "remap.frag"};
  Eigen::Matrix4d view = Eigen::Matrix4d::Identity(), projection = Eigen::Matrix4d::Identity();
  GLuint empty_vao = 0;
  GLuint line_vao = 0, line_vbo = 0;
  GLsizeiptr line_capacity = 0;
  GLuint map_texture = 0;
  const float* map_data = nullptr;  // the map uploaded last (re-uploaded when it changes)
  int map_width = 0, map_height = 0;

  void SetTransforms(const Eigen::Matrix4d& workbench_from_object) const {
    const Eigen::Matrix4d eye_from_object = view * workbench_from_object;
    mesh.Set("u_clip_from_object", Eigen::Matrix4f((projection * eye_from_object).cast<float>()));
    mesh.Set("u_eye_from_object", Eigen::Matrix4f(eye_from_object.cast<float>()));
    const Eigen::Matrix3d n = eye_from_object.topLeftCorner<3, 3>().inverse().transpose();
    mesh.Set("u_normal_eye_from_object", Eigen::Matrix3f(n.cast<float>()));
    mesh.Set("u_workbench_from_object", Eigen::Matrix4f(workbench_from_object.cast<float>()));
    const Eigen::Matrix3d nw = workbench_from_object.topLeftCorner<3, 3>().inverse().transpose();
    mesh.Set("u_normal_workbench_from_object", Eigen::Matrix3f(nw.cast<float>()));
  }

  void SetFlatColor(const Eigen::Vector4f& color) const {
    mesh.Set("u_color", color);
    mesh.Set("u_lit", 0);
    mesh.Set("u_use_vertex_color", 0);
    mesh.Set("u_use_texture", 0);
    mesh.Set("u_output", 0);
  }
};

Renderer::Renderer() : impl_(std::make_unique<Impl>()) {
  gl::CreateVertexArrays(1, &impl_->empty_vao);
  impl_->mesh.Set("u_texture", 0);
  impl_->remap.Set("u_canvas", 0);
  impl_->remap.Set("u_map", 1);
  internal::CheckGl("Renderer");
}

Renderer::~Renderer() {
  gl::DeleteVertexArrays(1, &impl_->empty_vao);
  if (impl_->line_vao) gl::DeleteVertexArrays(1, &impl_->line_vao);
  if (impl_->line_vbo) gl::DeleteBuffers(1, &impl_->line_vbo);
  if (impl_->map_texture) gl::DeleteTextures(1, &impl_->map_texture);
}

void Renderer::SetCamera(const Eigen::Matrix4d& view, const Eigen::Matrix4d& projection) {
  impl_->view = view;
  impl_->projection = projection;
}

void Renderer::Draw(const GpuMesh& gpu, const Eigen::Matrix4d& workbench_from_object, const DrawStyle& style) {
  const Impl& r = *impl_;
  const GpuMesh::Impl& m = gpu.impl();
  r.mesh.Use();
  r.SetTransforms(workbench_from_object);
  r.mesh.Set("u_output", static_cast<int>(style.output));
  // Geometry buffers hold exact values: no blending.
  const bool blend = style.output == Output::kColor;
  gl::Enable(GL_DEPTH_TEST);
  gl::DepthFunc(GL_LEQUAL);
  gl::Disable(GL_CULL_FACE);
  if (blend) {
    gl::Enable(GL_BLEND);
    gl::BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  } else {
    gl::Disable(GL_BLEND);
  }

  auto draw_parts = [&](bool shaded) {
    for (const auto& p : m.parts) {
      if (shaded) {
        r.mesh.Set("u_color", Eigen::Vector4f(style.color.cwiseProduct(p.base_color)));
        r.mesh.Set("u_lit", style.shading == Shading::kLit ? 1 : 0);
        r.mesh.Set("u_ambient", style.ambient);
        r.mesh.Set("u_use_vertex_color", style.use_vertex_colors && p.has_vertex_colors ? 1 : 0);
        const bool textured = style.use_textures && p.texture != 0;
        r.mesh.Set("u_use_texture", textured ? 1 : 0);
        if (textured) gl::BindTextureUnit(0, p.texture);
      }
      gl::BindVertexArray(p.vao);
      gl::DrawElements(GL_TRIANGLES, p.index_count, GL_UNSIGNED_INT, nullptr);
    }
  };

  switch (style.shading) {
    case Shading::kUnlit:
    case Shading::kLit:
      draw_parts(true);
      break;
    case Shading::kWireframe:
      gl::PolygonMode(GL_FRONT_AND_BACK, GL_LINE);
      draw_parts(true);
      gl::PolygonMode(GL_FRONT_AND_BACK, GL_FILL);
      break;
    case Shading::kOutline: {
      // 1. Depth only, pushed back a little, so that lines on the surface win the depth test.
      gl::ColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
      gl::Enable(GL_POLYGON_OFFSET_FILL);
      gl::PolygonOffset(1.0f, 1.0f);
      r.SetFlatColor(style.color);
      draw_parts(false);
      gl::Disable(GL_POLYGON_OFFSET_FILL);
      gl::ColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      // 2. Feature edges (creases, boundaries), hidden lines removed by the depth pass.
      if (m.edge_vertex_count > 0) {
        gl::BindVertexArray(m.edge_vao);
        gl::DrawArrays(GL_LINES, 0, m.edge_vertex_count);
      }
      // 3. Silhouette: edges of back faces show only where they meet the front faces' outline.
      gl::Enable(GL_CULL_FACE);
      gl::CullFace(GL_FRONT);
      gl::PolygonMode(GL_FRONT_AND_BACK, GL_LINE);
      draw_parts(false);
      gl::PolygonMode(GL_FRONT_AND_BACK, GL_FILL);
      gl::Disable(GL_CULL_FACE);
      break;
    }
  }
  gl::BindVertexArray(0);
  internal::CheckGl("Renderer::Draw");
}

void Renderer::DrawLines(const std::vector<Eigen::Vector3f>& segments, const Eigen::Vector4f& color) {
  if (segments.empty()) return;
  Impl& r = *impl_;
  const auto bytes = static_cast<GLsizeiptr>(segments.size() * sizeof(Eigen::Vector3f));
  if (bytes > r.line_capacity) {
    if (r.line_vbo) gl::DeleteBuffers(1, &r.line_vbo);
    if (!r.line_vao) gl::CreateVertexArrays(1, &r.line_vao);
    gl::CreateBuffers(1, &r.line_vbo);
    r.line_capacity = std::max<GLsizeiptr>(bytes, 4096);
    gl::NamedBufferData(r.line_vbo, r.line_capacity, nullptr, GL_DYNAMIC_DRAW);
    gl::VertexArrayVertexBuffer(r.line_vao, 0, r.line_vbo, 0, sizeof(Eigen::Vector3f));
    gl::EnableVertexArrayAttrib(r.line_vao, 0);
    gl::VertexArrayAttribFormat(r.line_vao, 0, 3, GL_FLOAT, GL_FALSE, 0);
    gl::VertexArrayAttribBinding(r.line_vao, 0, 0);
  }
  gl::NamedBufferSubData(r.line_vbo, 0, bytes, segments.data());
  r.mesh.Use();
  r.SetTransforms(Eigen::Matrix4d::Identity());
  r.SetFlatColor(color);
  gl::Enable(GL_DEPTH_TEST);
  gl::DepthFunc(GL_LEQUAL);
  gl::BindVertexArray(r.line_vao);
  gl::DrawArrays(GL_LINES, 0, static_cast<GLsizei>(segments.size()));
  gl::BindVertexArray(0);
  internal::CheckGl("Renderer::DrawLines");
}

void Renderer::Remap(RenderTarget& canvas, const std::vector<float>& map, RenderTarget& output) {
  Impl& r = *impl_;
  const int w = output.width(), h = output.height();
  SAR_CHECK_MSG(map.size() == static_cast<size_t>(w) * h * 2, "remap size does not match the output");
  if (r.map_data != map.data() || r.map_width != w || r.map_height != h) {
    if (r.map_texture) gl::DeleteTextures(1, &r.map_texture);
    gl::CreateTextures(GL_TEXTURE_2D, 1, &r.map_texture);
    gl::TextureStorage2D(r.map_texture, 1, GL_RG32F, w, h);
    gl::PixelStorei(GL_UNPACK_ALIGNMENT, 4);
    gl::TextureSubImage2D(r.map_texture, 0, 0, 0, w, h, GL_RG, GL_FLOAT, map.data());
    gl::TextureParameteri(r.map_texture, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl::TextureParameteri(r.map_texture, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    r.map_data = map.data();
    r.map_width = w;
    r.map_height = h;
  }
  canvas.Resolve();
  output.BeginDraw();
  gl::Disable(GL_DEPTH_TEST);
  gl::Disable(GL_BLEND);
  r.remap.Use();
  r.remap.Set("u_canvas_size",
              Eigen::Vector2f(static_cast<float>(canvas.width()), static_cast<float>(canvas.height())));
  r.remap.Set("u_output_height", h);
  gl::BindTextureUnit(0, canvas.impl().color_texture);
  gl::BindTextureUnit(1, r.map_texture);
  gl::BindVertexArray(r.empty_vao);
  gl::DrawArrays(GL_TRIANGLES, 0, 3);
  gl::BindVertexArray(0);
  internal::CheckGl("Renderer::Remap");
}

}  // namespace sar::gfx
