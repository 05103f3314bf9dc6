#include "sar/camera/gl_projection.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sar/core/error.h"

namespace sar {

void ClipRange::Check() const {
  SAR_CHECK_MSG(near_m > 0 && far_m > near_m && std::isfinite(far_m),
                "clip range must satisfy 0 < near < far (near " << near_m << ", far " << far_m << ")");
}

Eigen::Matrix4d GlProjectionMatrix(const PinholeCamera& c, const ClipRange& clip) {
  c.Check();
  clip.Check();
  const double w = c.width, h = c.height, n = clip.near_m, f = clip.far_m;
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m(0, 0) = 2 * c.fx / w;
  m(0, 1) = -2 * c.skew / w;
  m(0, 2) = 1 - 2 * (c.cx + 0.5) / w;
  m(1, 1) = 2 * c.fy / h;
  m(1, 2) = 2 * (c.cy + 0.5) / h - 1;
  m(2, 2) = -(f + n) / (f - n);
  m(2, 3) = -2 * f * n / (f - n);
  m(3, 2) = -1;
  return m;
}

Eigen::Matrix4d GlViewMatrix(const Pose& camera_from_world) {
  Eigen::Matrix4d flip = Eigen::Matrix4d::Identity();
  flip(1, 1) = -1;
  flip(2, 2) = -1;
  return flip * camera_from_world.Matrix();
}

Eigen::Vector2d PixelFromClip(const Eigen::Vector4d& clip, int width, int height) {
  const double xn = clip.x() / clip.w(), yn = clip.y() / clip.w();
  const double xw = (xn + 1) * 0.5 * width, yw = (yn + 1) * 0.5 * height;
  return {xw - 0.5, height - yw - 0.5};
}

Pose LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d y = -up + up.dot(z) * z;  // image down = -up, made orthogonal to z
  SAR_CHECK_MSG(y.norm() > 1e-9, "LookAt: up is parallel to the viewing direction");
  y.normalize();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return {r, eye};
}

DistortionRemap BuildDistortionRemap(const PinholeCamera& camera, double supersample, double max_scale) {
  camera.Check();
  SAR_CHECK(supersample >= 1.0 && max_scale >= 1.0);
  const int w = camera.width, h = camera.height;
  // Normalised undistorted coordinates of every output pixel.
  std::vector<Eigen::Vector2d> rays(static_cast<size_t>(w) * h);
  std::vector<char> valid(rays.size(), 0);
  PinholeCamera ideal = camera;
  ideal.distortion = {};
  // Allowed canvas region in the ideal image, in pixels.
  const double lim_u0 = -(max_scale - 1) / 2 * w, lim_u1 = w + (max_scale - 1) / 2 * w;
  const double lim_v0 = -(max_scale - 1) / 2 * h, lim_v1 = h + (max_scale - 1) / 2 * h;
  double umin = std::numeric_limits<double>::max(), vmin = umin, umax = -umin, vmax = -umin;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const size_t i = static_cast<size_t>(v) * w + u;
      const auto n = camera.Undistort(camera.NormalizedFromPixel({u, v}));
      if (!n) continue;
      const Eigen::Vector2d px = ideal.PixelFromNormalized(*n);
      if (px.x() < lim_u0 || px.x() > lim_u1 || px.y() < lim_v0 || px.y() > lim_v1) continue;
      rays[i] = *n;
      valid[i] = 1;
      umin = std::min(umin, px.x());
      umax = std::max(umax, px.x());
      vmin = std::min(vmin, px.y());
      vmax = std::max(vmax, px.y());
    }
  }
  DistortionRemap out;
  if (umin > umax) {  // nothing valid: an all-black image
    out.canvas = ideal;
    out.map.assign(rays.size() * 2, -1e9f);
    return out;
  }
  // Canvas: the ideal camera shifted so that [umin, umax] x [vmin, vmax] (plus a 2-pixel margin
  // for the bilinear footprint) lies inside it, then scaled by `supersample`.
  const double margin = 2.0;
  const double u0 = std::floor(umin - margin), v0 = std::floor(vmin - margin);
  PinholeCamera shifted = ideal;
  shifted.cx -= u0;
  shifted.cy -= v0;
  shifted.width = static_cast<int>(std::ceil(umax + margin - u0)) + 1;
  shifted.height = static_cast<int>(std::ceil(vmax + margin - v0)) + 1;
  out.canvas = supersample == 1.0 ? shifted : shifted.Scaled(supersample);
  out.map.resize(rays.size() * 2);
  for (size_t i = 0; i < rays.size(); ++i) {
    if (!valid[i]) {
      out.map[2 * i] = out.map[2 * i + 1] = -1e9f;
      continue;
    }
    const Eigen::Vector2d px = out.canvas.PixelFromNormalized(rays[i]);
    out.map[2 * i] = static_cast<float>(px.x());
    out.map[2 * i + 1] = static_cast<float>(px.y());
  }
  return out;
}

}  // namespace sar
