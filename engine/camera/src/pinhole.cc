#include "sar/camera/pinhole.h"

#include <Eigen/LU>
#include <cmath>
#include <sstream>

#include "sar/core/error.h"

namespace sar {

std::string PinholeCamera::Problem() const {
  std::ostringstream os;
  if (width <= 0 || height <= 0)
    os << "image size must be positive (got " << width << "x" << height << ")";
  else if (width > kMaxImageSide || height > kMaxImageSide) {
    os << "image size must be at most " << kMaxImageSide << "x" << kMaxImageSide << " (got " << width << "x" << height
       << ")";
  } else if (!(fx > 0) || !(fy > 0))
    os << "focal lengths must be positive (fx " << fx << ", fy " << fy << ")";
  else {
    const double v[] = {skew, cx, cy, distortion.k1, distortion.k2, distortion.p1, distortion.p2, distortion.k3};
    for (double x : v) {
      if (!std::isfinite(x)) {
        os << "intrinsics contain a non-finite value";
        break;
      }
    }
    if (std::isinf(fx) || std::isinf(fy)) os << "focal lengths must be finite";
  }
  return os.str();
}

void PinholeCamera::Check() const {
  const std::string p = Problem();
  SAR_CHECK_MSG(p.empty(), p);
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx, skew, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

std::vector<Eigen::Vector3f> PinholeCamera::PixelRays() const {
  std::vector<Eigen::Vector3f> rays(static_cast<size_t>(width) * height, Eigen::Vector3f::Zero());
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (auto r = Undistort(NormalizedFromPixel({x, y}))) {
        rays[static_cast<size_t>(y) * width + x] =
            Eigen::Vector3f(static_cast<float>(r->x()), static_cast<float>(r->y()), 1.0f);
      }
    }
  }
  return rays;
}

PinholeCamera PinholeCamera::FromK(int width, int height, const Eigen::Matrix3d& k, const Distortion& distortion) {
  PinholeCamera c;
  c.width = width;
  c.height = height;
  c.fx = k(0, 0);
  c.skew = k(0, 1);
  c.cx = k(0, 2);
  c.fy = k(1, 1);
  c.cy = k(1, 2);
  c.distortion = distortion;
  return c;
}

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& n) const {
  const Distortion& d = distortion;
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  return {x * radial + 2 * d.p1 * x * y + d.p2 * (r2 + 2 * x * x),
          y * radial + d.p1 * (r2 + 2 * y * y) + 2 * d.p2 * x * y};
}

std::optional<Eigen::Vector2d> PinholeCamera::Undistort(const Eigen::Vector2d& target) const {
  if (distortion.IsZero()) return target;
  const Distortion& d = distortion;
  Eigen::Vector2d p = target;
  for (int iter = 0; iter < 50; ++iter) {
    const double x = p.x(), y = p.y();
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
    const double dradial = d.k1 + r2 * (2 * d.k2 + 3 * r2 * d.k3);  // d radial / d r2
    // Jacobian of Distort at p.
    Eigen::Matrix2d j;
    j(0, 0) = radial + 2 * x * x * dradial + 2 * d.p1 * y + 6 * d.p2 * x;
    j(0, 1) = 2 * x * y * dradial + 2 * d.p1 * x + 2 * d.p2 * y;
    j(1, 0) = 2 * x * y * dradial + 2 * d.p1 * x + 2 * d.p2 * y;
    j(1, 1) = radial + 2 * y * y * dradial + 6 * d.p1 * y + 2 * d.p2 * x;
    const Eigen::Vector2d residual = Distort(p) - target;
    if (residual.norm() < 1e-14) return p;
    if (std::abs(j.determinant()) < 1e-12) return std::nullopt;
    p -= j.inverse() * residual;
    if (!p.allFinite() || p.norm() > 1e3) return std::nullopt;
  }
  if ((Distort(p) - target).norm() < 1e-10) return p;
  return std::nullopt;
}

Eigen::Vector2d PinholeCamera::PixelFromNormalized(const Eigen::Vector2d& n) const {
  return {fx * n.x() + skew * n.y() + cx, fy * n.y() + cy};
}

Eigen::Vector2d PinholeCamera::NormalizedFromPixel(const Eigen::Vector2d& px) const {
  const double y = (px.y() - cy) / fy;
  return {(px.x() - cx - skew * y) / fx, y};
}

Eigen::Vector2d PinholeCamera::Project(const Eigen::Vector3d& p) const {
  SAR_CHECK_MSG(p.z() > 0, "point behind the camera: z = " << p.z());
  return PixelFromNormalized(Distort(p.head<2>() / p.z()));
}

Eigen::Vector2d PinholeCamera::ProjectIdeal(const Eigen::Vector3d& p) const {
  SAR_CHECK_MSG(p.z() > 0, "point behind the camera: z = " << p.z());
  return PixelFromNormalized(p.head<2>() / p.z());
}

std::optional<Eigen::Vector3d> PinholeCamera::Unproject(const Eigen::Vector2d& pixel) const {
  const auto n = Undistort(NormalizedFromPixel(pixel));
  if (!n) return std::nullopt;
  return Eigen::Vector3d(n->x(), n->y(), 1.0);
}

bool PinholeCamera::InImage(const Eigen::Vector2d& px) const {
  return px.x() >= -0.5 && px.y() >= -0.5 && px.x() < width - 0.5 && px.y() < height - 0.5;
}

PinholeCamera PinholeCamera::Scaled(double factor) const {
  // Pixel centres: u_scaled + 0.5 = factor * (u + 0.5).
  PinholeCamera c = *this;
  c.width = static_cast<int>(std::lround(width * factor));
  c.height = static_cast<int>(std::lround(height * factor));
  c.fx *= factor;
  c.fy *= factor;
  c.skew *= factor;
  c.cx = (cx + 0.5) * factor - 0.5;
  c.cy = (cy + 0.5) * factor - 0.5;
  return c;
}

}  // namespace sar
