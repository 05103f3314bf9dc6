#pragma once
// The simulated workbench: renders what the camera sees while the projector shows an image, and
// what the depth sensor measures, with the noise of real devices and with ground truth.
//
// How: the GPU renders geometry buffers (workbench position, normal, albedo per pixel) from the
// camera, the projector (the shadow map) and the depth sensor; the light transport and the noise
// are computed on the CPU with the same camera model the rest of the project uses, so the
// ground truth (which projector pixel lights which camera pixel) is exact by construction.

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sar/gfx/platform.h"
#include "sar/rig/rig.h"
#include "sar/scene/scene.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sensing/frames.h"

namespace sar::sim {

struct CameraShot {
  ColorFrame frame;
  /// Ground truth: for each camera pixel, the projector pixel (u, v) whose light it sees, or NaN
  /// where no projector light reaches it (shadow, off the projector image, facing away).
  std::vector<float> projector_uv;
  /// Ground truth: 1 where the camera sees a surface of the scene (bench, board, part, hand).
  std::vector<uint8_t> surface;
};

/// The twin's true devices: the design (the rig file's values, or with a calibration the values
/// the file drew) moved by the rig's mounting tolerances, deterministic for the rig's seed. What
/// a Simulator renders with. The runtime never sees it: it believes the calibration.
rig::Rig TwinTruth(const rig::Rig& belief);

/// Where the projector's light lands against where the runtime means it to, at one height.
struct OverlayErrorAtHeight {
  double height_m = 0;
  std::vector<Eigen::Vector3d> points;  ///< workbench points the projector reaches
  std::vector<double> error_m;          ///< per point: distance from it to where its light lands
};
/// Ground truth of the overlay error over a work volume: each point of a grid over `area`
/// (x, y in the workbench frame, every `step_m`) at each height is drawn where the believed
/// projector puts it; the true projector's ray through that pixel meets the plane at that
/// height at some distance from the point. Analytic, without rendering.
std::vector<OverlayErrorAtHeight> OverlayError(const rig::ProjectorDevice& truth,
                                               const rig::ProjectorDevice& belief,
                                               const std::vector<double>& heights_m,
                                               const Eigen::AlignedBox2d& area,
                                               double step_m);

/// Where the light of projector pixel `px` lands on the plane z = 0 of `workbench_from_plane`,
/// in that plane's x, y: the ray of `projector` (the twin's true one, for ground truth) through
/// the pixel. nullopt when the ray runs parallel to the plane or away from it.
std::optional<Eigen::Vector2d> WhereLightLands(const rig::ProjectorDevice& projector,
                                               const Eigen::Vector2d& px,
                                               const Pose& workbench_from_plane);

/// Ground truth of a closed-loop validation square: where the light of projector pixel `px`
/// lands on a chessboard's printed face (`workbench_from_face`, its first inner corner at the
/// origin, squares `square_m`), minus the square centre nearest to `near` (workbench frame): a
/// vector in the workbench frame, metres. nullopt when the light misses the face's plane.
std::optional<Eigen::Vector3d> LightOffsetFromSquare(const rig::ProjectorDevice& projector,
                                                     const Eigen::Vector2d& px,
                                                     const Pose& workbench_from_face,
                                                     double square_m,
                                                     const Eigen::Vector3d& near);

/// Pixels [x0, x1) x [y0, y1).
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

class Simulator {
 public:
  /// Builds the twin of `rig` (TwinTruth) and loads its meshes; needs the platform for
  /// rendering (any headless one will do).
  Simulator(const rig::Rig& rig, gfx::Platform& platform);
  ~Simulator();

  /// The twin's truth: its true devices and scene (ground truth for tests).
  const rig::Rig& rig() const;
  /// Moves a part (by name: where it starts, before any carry) or the chessboard; ground truth
  /// for tests and scripted sessions. A part in a bin stands in it as the rig says (SimPart).
  void SetPartPose(const std::string& name, const Pose& workbench_from_object);
  Pose PartPose(const std::string& name) const;
  void SetChessboardPose(const Pose& workbench_from_board);
  /// Moves the depth sensor (a hand-held scan): the next RenderDepth sees from here.
  void SetDepthSensorPose(const Pose& workbench_from_depth);
  /// Moves the colour camera (an RGB-D sensor's colour camera moves with its depth sensor).
  void SetCameraPose(const Pose& workbench_from_camera);

  /// The camera's view at time t while the projector shows `projector_image` (projector size,
  /// RGBA; empty: the projector is off). Deterministic for (rig seed, frame_index).
  CameraShot RenderCamera(const Image& projector_image, double t_s, uint64_t frame_index);
  /// The camera's images of one scene state under several projector images (a gray-code
  /// capture): geometry, shadows and light transport are computed once. Frame i gets the noise
  /// of frame index first_frame_index + i.
  std::vector<Image> RenderCameraSequence(const std::vector<Image>& projector_images,
                                          double t_s,
                                          uint64_t first_frame_index);
  /// The depth sensor's infrared image at time t with its pattern projector covered (an IR flood
  /// light instead): what a sensor's IR camera sees of a printed board, for registration.
  Image RenderDepthInfrared(double t_s, uint64_t frame_index);
  /// The depth sensor's frame at time t (millimetres, 0 = no reading). With `only`, the noise is
  /// drawn for those pixels alone and the rest read 0 (tests that look at a few buttons over
  /// simulated minutes). While the scene does not move, its geometry is not rendered again.
  DepthFrame RenderDepth(double t_s, uint64_t frame_index, const PixelRect* only = nullptr);
  /// The finger from now on: its radius (the mesh scaled, length too), its tilt from vertical,
  /// and the direction it comes from (0: the operator's side, -y; 90: from +x).
  void SetFinger(double radius_m, double tilt_deg, double azimuth_deg);
  /// Replaces the scripted fingertip path (an empty list: no hand in view).
  void SetHand(std::vector<rig::HandKeyframe> keyframes);
  /// Plays a scripted operator: the hand's path and the parts it carries (rig::Carry), from the
  /// parts' poses as they stand now. InputError for a carry of a part the twin lacks, or carries
  /// that overlap.
  void Play(const rig::OperatorScript& script);
  /// Ground truth: where a part is at time t (its pose, moved by the carries up to t).
  Pose PartPoseAt(const std::string& name, double t_s) const;
  /// Ground truth: the fingertip at time t (nullopt: no hand in view).
  std::optional<Eigen::Vector3d> FingertipAt(double t_s) const;
  /// The scene as drawn at time t (bench, board, parts, hand) for overlays.
  Scene SceneAt(double t_s) const;

 private:
  struct Transport;
  Transport PrepareTransport(double t_s);
  void DepthTruth(const Scene& scene, const PixelRect* only);
  CameraShot Shade(const Transport& transport, const Image& projector_image, double t_s, uint64_t frame_index) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A FrameSource over the simulator: depth at the sensor's rate (time = index / fps) and camera
/// frames with the projector dark. For sessions, tools and tests that want the common interface.
std::unique_ptr<FrameSource> MakeSimSource(Simulator& sim);

}  // namespace sar::sim
