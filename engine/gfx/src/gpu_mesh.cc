#include "gfx_impl.h"
#include "gl_objects.h"

namespace sar::gfx {
namespace {
constexpr int kFloatsPerVertex = 12;  // position 3, normal 3, colour 4, uv 2

void SetupVertexLayout(GLuint vao, GLuint vbo, GLuint ibo) {
  gl::VertexArrayVertexBuffer(vao, 0, vbo, 0, kFloatsPerVertex * sizeof(float));
  if (ibo) gl::VertexArrayElementBuffer(vao, ibo);
  const GLint sizes[] = {3, 3, 4, 2};
  GLuint offset = 0;
  for (GLuint a = 0; a < 4; ++a) {
    gl::EnableVertexArrayAttrib(vao, a);
    gl::VertexArrayAttribFormat(vao, a, sizes[a], GL_FLOAT, GL_FALSE, offset * sizeof(float));
    gl::VertexArrayAttribBinding(vao, a, 0);
    offset += static_cast<GLuint>(sizes[a]);
  }
}
}  // namespace

GpuMesh::GpuMesh(const Mesh& mesh, float crease_deg) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  for (const Image& img : mesh.textures) {
    GLuint tex = 0;
    gl::CreateTextures(GL_TEXTURE_2D, 1, &tex);
    int levels = 1;
    for (int s = std::max(img.width, img.height); s > 1; s /= 2) ++levels;
    gl::TextureStorage2D(tex, levels, GL_RGBA8, img.width, img.height);
    gl::PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    // Rows top-first at t = 0, matching glTF's texture coordinates (origin top-left).
    gl::TextureSubImage2D(tex, 0, 0, 0, img.width, img.height, GL_RGBA, GL_UNSIGNED_BYTE, img.rgba.data());
    gl::GenerateTextureMipmap(tex);
    gl::TextureParameteri(tex, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
    gl::TextureParameteri(tex, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    m.textures.push_back(tex);
  }
  for (const MeshPrimitive& p : mesh.primitives) {
    Impl::Part part;
    std::vector<float> v(p.positions.size() * kFloatsPerVertex);
    for (size_t i = 0; i < p.positions.size(); ++i) {
      float* d = &v[i * kFloatsPerVertex];
      const Eigen::Vector3f n = i < p.normals.size() ? p.normals[i] : Eigen::Vector3f::UnitZ();
      const Eigen::Vector4f c = i < p.colors.size() ? p.colors[i] : Eigen::Vector4f::Ones();
      const Eigen::Vector2f uv = i < p.uvs.size() ? p.uvs[i] : Eigen::Vector2f::Zero();
      const float vals[kFloatsPerVertex] = {p.positions[i].x(),
                                            p.positions[i].y(),
                                            p.positions[i].z(),
                                            n.x(),
                                            n.y(),
                                            n.z(),
                                            c[0],
                                            c[1],
                                            c[2],
                                            c[3],
                                            uv.x(),
                                            uv.y()};
      std::copy(vals, vals + kFloatsPerVertex, d);
    }
    gl::CreateBuffers(1, &part.vbo);
    gl::NamedBufferStorage(part.vbo, static_cast<GLsizeiptr>(v.size() * sizeof(float)), v.data(), 0);
    gl::CreateBuffers(1, &part.ibo);
    gl::NamedBufferStorage(part.ibo, static_cast<GLsizeiptr>(p.indices.size() * sizeof(uint32_t)), p.indices.data(), 0);
    gl::CreateVertexArrays(1, &part.vao);
    SetupVertexLayout(part.vao, part.vbo, part.ibo);
    part.index_count = static_cast<GLsizei>(p.indices.size());
    part.has_vertex_colors = !p.colors.empty();
    if (p.material >= 0 && p.material < static_cast<int>(mesh.materials.size())) {
      const MeshMaterial& mat = mesh.materials[p.material];
      part.base_color = mat.base_color;
      if (mat.texture >= 0 && mat.texture < static_cast<int>(m.textures.size()) && !p.uvs.empty()) {
        part.texture = m.textures[mat.texture];
      }
    }
    m.triangles += p.indices.size() / 3;
    m.parts.push_back(part);
  }
  // Feature edges for the outline mode, as plain vertices (normal, colour, uv unused).
  const std::vector<Eigen::Vector3f> edges = FeatureEdges(mesh, crease_deg);
  std::vector<float> ev(edges.size() * kFloatsPerVertex, 1.0f);
  for (size_t i = 0; i < edges.size(); ++i) std::copy(edges[i].data(), edges[i].data() + 3, &ev[i * kFloatsPerVertex]);
  m.edge_vertex_count = static_cast<GLsizei>(edges.size());
  if (!ev.empty()) {
    gl::CreateBuffers(1, &m.edge_vbo);
    gl::NamedBufferStorage(m.edge_vbo, static_cast<GLsizeiptr>(ev.size() * sizeof(float)), ev.data(), 0);
    gl::CreateVertexArrays(1, &m.edge_vao);
    SetupVertexLayout(m.edge_vao, m.edge_vbo, 0);
  }
  internal::CheckGl("GpuMesh");
}

GpuMesh::~GpuMesh() {
  for (auto& p : impl_->parts) {
    gl::DeleteVertexArrays(1, &p.vao);
    gl::DeleteBuffers(1, &p.vbo);
    gl::DeleteBuffers(1, &p.ibo);
  }
  if (!impl_->textures.empty())
    gl::DeleteTextures(static_cast<GLsizei>(impl_->textures.size()), impl_->textures.data());
  if (impl_->edge_vao) gl::DeleteVertexArrays(1, &impl_->edge_vao);
  if (impl_->edge_vbo) gl::DeleteBuffers(1, &impl_->edge_vbo);
}

size_t GpuMesh::triangle_count() const { return impl_->triangles; }

}  // namespace sar::gfx
