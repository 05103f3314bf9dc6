#pragma once
// The one place where OpenCV's camera model becomes OpenGL's (docs/projector_model.md has the
// derivation with a picture). Everything that renders from a camera or projector goes through it.
//
// OpenGL eye space: x right, y up, z backwards (the camera looks along -z). OpenCV camera space:
// x right, y down, z forward. So  p_eye = diag(1, -1, -1) * p_cv  (GlViewMatrix does this).
//
// Window coordinates: OpenGL puts the centre of pixel column i at x_w = i + 0.5 and counts rows
// from the bottom; OpenCV puts the centre of pixel (i, j) at (i, j) and counts rows from the top.
// So a point at OpenCV pixel (u, v) must land at  x_w = u + 0.5,  y_w = H - (v + 0.5).
// With ndc = 2 * window / size - 1 and clip w = -z_eye = z_cv, the rows of the projection are
//   row 0:  [ 2 fx / W,  -2 s / W,   1 - 2 (cx + 0.5) / W,   0 ]
//   row 1:  [ 0,          2 fy / H,  2 (cy + 0.5) / H - 1,   0 ]
//   row 2:  [ 0,          0,         -(f + n) / (f - n),   -2 f n / (f - n) ]
//   row 3:  [ 0,          0,         -1,                     0 ]
// This is the seed paper's glOrtho' x Q' with its y flip (cy' = H - cy) and the half-pixel shift
// written out, which the printed equation leaves out. Depth is OpenGL's usual [-1, 1] mapping.

#include <Eigen/Core>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"

namespace sar {

/// Near and far clip planes, metres.
struct ClipRange {
  double near_m = 0.1;  ///< nearest rendered distance along the optical axis, metres (> 0)
  double far_m = 5.0;   ///< farthest rendered distance, metres (> near_m)
  void Check() const;
};

/// OpenGL projection matrix from OpenCV intrinsics (distortion is not representable in a matrix;
/// see DistortionRemap). Multiply eye-space points (GlViewMatrix * p_world).
Eigen::Matrix4d GlProjectionMatrix(const PinholeCamera& camera, const ClipRange& clip = {});

/// OpenGL view matrix (world -> eye) from an OpenCV pose camera_from_world.
Eigen::Matrix4d GlViewMatrix(const Pose& camera_from_world);

/// The OpenCV pixel a clip-space point lands on after the perspective divide and the viewport
/// transform to a width x height viewport. Used by tests and tools to check the matrices.
Eigen::Vector2d PixelFromClip(const Eigen::Vector4d& clip, int width, int height);

/// workbench_from_camera for a camera at `eye` looking at `target`, with the image's up direction
/// (-y of the camera) as close as possible to `up`. OpenCV axes.
Pose LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

/// How to draw a distorted camera with a distortion-free renderer: render the scene from
/// `canvas` (same rays, no distortion, big enough to hold every ray of the distorted image),
/// then fill each output pixel by sampling the canvas at map[2 * (v * width + u) + {0, 1}]
/// (canvas pixel coordinates, OpenCV convention; -1e9 where the ray cannot be computed).
struct DistortionRemap {
  PinholeCamera canvas;
  std::vector<float> map;
};

/// Builds the remap for `camera`. `supersample` scales the canvas resolution (>= 1).
/// The canvas is at most `max_scale` times the camera's image in each direction; rays beyond it
/// (extreme distortion) are marked invalid and render black.
DistortionRemap BuildDistortionRemap(const PinholeCamera& camera, double supersample = 1.0, double max_scale = 3.0);

}  // namespace sar
