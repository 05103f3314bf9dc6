#pragma once
// Internal GL helpers: programs from embedded shaders, uniform setters, error checks.

#include <Eigen/Core>
#include <string>

#include "gl_api.h"

namespace sar::gfx::internal {

/// Throws CheckError with the GL error name if the GL error flag is set (a bug, not bad input).
void CheckGl(const char* what);

class Program {
 public:
  Program(const char* vertex_shader, const char* fragment_shader);  ///< names in shaders/
  ~Program();
  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;
  void Use() const;
  GLint Uniform(const char* name) const;
  void Set(const char* name, const Eigen::Matrix4f& m) const;
  void Set(const char* name, const Eigen::Matrix3f& m) const;
  void Set(const char* name, const Eigen::Vector4f& v) const;
  void Set(const char* name, const Eigen::Vector2f& v) const;
  void Set(const char* name, float v) const;
  void Set(const char* name, int v) const;

 private:
  GLuint id_ = 0;
};

}  // namespace sar::gfx::internal
