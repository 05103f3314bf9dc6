#pragma once
// The pinhole camera model used for every camera-like device (colour camera, projector, depth
// sensor). It is OpenCV's model, stated once here:
//
//  - Camera frame: x right, y down, z forward (the optical axis). Metres.
//  - Pixel coordinates: the centre of the top-left pixel is (0, 0); u grows right, v grows down.
//  - A point p = (x, y, z) with z > 0 projects as
//        x' = x / z, y' = y / z                                (normalised coordinates)
//        r2 = x'^2 + y'^2
//        x'' = x' (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x' y' + p2 (r2 + 2 x'^2)
//        y'' = y' (1 + k1 r2 + k2 r2^2 + k3 r2^3) + p1 (r2 + 2 y'^2) + 2 p2 x' y'
//        u = fx x'' + skew y'' + cx,   v = fy y'' + cy
//    The skew term is the one of K = [fx skew cx; 0 fy cy; 0 0 1] (Bouguet's alpha_c * fx).
//    Note: cv::projectPoints and cv::undistortPoints ignore K(0,1); with skew = 0 this model and
//    OpenCV's agree exactly.
//
// A projector is the same model run backwards: projector pixel (u, v) emits light along the ray
// Unproject(u, v). Its principal point is usually far from the image centre (near or below the
// bottom edge), which this model allows: cx, cy may lie outside the image.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace sar {

/// Brown-Conrady lens distortion in OpenCV's order (k1, k2, p1, p2, k3).
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  bool IsZero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

struct PinholeCamera {
  /// The largest image side any device may have (a 16K projector or camera). Larger sizes in a
  /// file are errors, not allocations.
  static constexpr int kMaxImageSide = 16384;

  int width = 0;    ///< image width, pixels
  int height = 0;   ///< image height, pixels
  double fx = 0;    ///< focal length along x, pixels
  double fy = 0;    ///< focal length along y, pixels
  double skew = 0;  ///< K(0,1), pixels (0 for most lenses)
  double cx = 0;    ///< principal point x, pixels (may be outside the image)
  double cy = 0;    ///< principal point y, pixels (may be outside the image)
  Distortion distortion;

  /// Throws CheckError unless sizes are in (0, kMaxImageSide], focal lengths positive and all values finite.
  void Check() const;
  /// Like Check, but returns a message for the user (empty when valid).
  std::string Problem() const;

  Eigen::Matrix3d K() const;
  static PinholeCamera FromK(int width, int height, const Eigen::Matrix3d& k, const Distortion& distortion = {});

  /// Normalised (x', y') -> distorted normalised (x'', y'').
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  /// Inverse of Distort by Newton's method; nullopt if it does not converge (a point outside the
  /// region where the distortion polynomial is invertible).
  std::optional<Eigen::Vector2d> Undistort(const Eigen::Vector2d& distorted) const;

  /// Camera-frame point -> pixel, with distortion. Precondition: p.z() > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& p_in_camera) const;
  /// Camera-frame point -> pixel, ignoring distortion (what the GL projection matrix computes).
  Eigen::Vector2d ProjectIdeal(const Eigen::Vector3d& p_in_camera) const;
  /// Pixel -> ray direction with z = 1 (distortion removed); nullopt if undistortion fails.
  std::optional<Eigen::Vector3d> Unproject(const Eigen::Vector2d& pixel) const;
  /// The z = 1 ray of every pixel centre, row-major (width x height), distortion removed; zero
  /// where undistortion fails. A depth reading z at pixel i is the point rays[i] * z. Every
  /// depth consumer (touch, tracking, scans, fusion) back-projects with these.
  std::vector<Eigen::Vector3f> PixelRays() const;

  /// Distorted normalised coordinates -> pixel, and back (the linear part, K).
  Eigen::Vector2d PixelFromNormalized(const Eigen::Vector2d& n) const;
  Eigen::Vector2d NormalizedFromPixel(const Eigen::Vector2d& pixel) const;

  /// True if the pixel lies inside the image (pixel centres 0..width-1, plus half a pixel).
  bool InImage(const Eigen::Vector2d& pixel) const;

  /// The same camera for an image scaled by `factor` (e.g. 0.5 for half resolution).
  PinholeCamera Scaled(double factor) const;
};

}  // namespace sar
