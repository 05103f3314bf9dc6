#include "gl_objects.h"

#include <vector>

#include "sar/core/error.h"
#include "sar/shaders/shaders.h"

namespace sar::gfx::internal {
namespace {

GLuint Compile(GLenum type, const char* name) {
  const char* src = shaders::Find(name);
  SAR_CHECK_MSG(src, "no embedded shader " << name);
  const GLuint s = gl::CreateShader(type);
  gl::ShaderSource(s, 1, &src, nullptr);
  gl::CompileShader(s);
  GLint ok = 0;
  gl::GetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    gl::GetShaderiv(s, GL_INFO_LOG_LENGTH, &len);
    std::vector<char> log(static_cast<size_t>(len) + 1);
    gl::GetShaderInfoLog(s, len, nullptr, log.data());
    SAR_CHECK_MSG(false, "shader " << name << " does not compile:\n" << log.data());
  }
  return s;
}

}  // namespace

void CheckGl(const char* what) {
  const GLenum e = gl::GetError();
  SAR_CHECK_MSG(e == GL_NO_ERROR, "OpenGL error 0x" << std::hex << e << " in " << what);
}

Program::Program(const char* vs, const char* fs) {
  const GLuint v = Compile(GL_VERTEX_SHADER, vs), f = Compile(GL_FRAGMENT_SHADER, fs);
  id_ = gl::CreateProgram();
  gl::AttachShader(id_, v);
  gl::AttachShader(id_, f);
  gl::LinkProgram(id_);
  gl::DeleteShader(v);
  gl::DeleteShader(f);
  GLint ok = 0;
  gl::GetProgramiv(id_, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096] = {0};
    gl::GetProgramInfoLog(id_, sizeof log - 1, nullptr, log);
    SAR_CHECK_MSG(false, "program " << vs << " + " << fs << " does not link:\n" << log);
  }
}

Program::~Program() {
  if (id_) gl::DeleteProgram(id_);
}

void Program::Use() const { gl::UseProgram(id_); }
GLint Program::Uniform(const char* name) const { return gl::GetUniformLocation(id_, name); }
void Program::Set(const char* n, const Eigen::Matrix4f& m) const {
  gl::ProgramUniformMatrix4fv(id_, Uniform(n), 1, GL_FALSE, m.data());
}
void Program::Set(const char* n, const Eigen::Matrix3f& m) const {
  gl::ProgramUniformMatrix3fv(id_, Uniform(n), 1, GL_FALSE, m.data());
}
void Program::Set(const char* n, const Eigen::Vector4f& v) const {
  gl::ProgramUniform4fv(id_, Uniform(n), 1, v.data());
}
void Program::Set(const char* n, const Eigen::Vector2f& v) const {
  gl::ProgramUniform2fv(id_, Uniform(n), 1, v.data());
}
void Program::Set(const char* n, float v) const { gl::ProgramUniform1f(id_, Uniform(n), v); }
void Program::Set(const char* n, int v) const { gl::ProgramUniform1i(id_, Uniform(n), v); }

}  // namespace sar::gfx::internal
