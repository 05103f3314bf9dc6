#pragma once
// Simulated scans of a part (docs/scanning.md): the part turned on a turntable in front of a
// fixed RGB-D sensor, or a hand-held RGB-D sensor moved once round the part. Each capture carries
// its ground truth.
#include <Eigen/Core>
#include <string>

#include "sar/assets/mesh.h"
#include "sar/core/pose.h"
#include "sar/sensing/frames.h"
#include "sar/sim/simulator.h"

namespace sar::sim {

enum class ScanPathKind { kTurntable, kHandHeld };
/// "turntable" / "handheld"; InputError naming the value otherwise.
ScanPathKind ParseScanPathKind(const std::string& name);

struct ScanPath {
  ScanPathKind kind = ScanPathKind::kTurntable;
  std::string part;                        ///< the rig's part to scan (by name)
  int frames = 48;                         ///< captures per full turn; capture `frames` is the first again
  double distance_m = 0.55;                ///< sensor to the part's centre
  double elevation_deg = 40;               ///< above the bench
  Eigen::Vector3d centre{0.0, 0.25, 0.0};  ///< the turntable's centre on the bench (workbench frame)
  double aim_height_m = 0.03;              ///< the sensor looks at the centre raised by this
  Pose depth_from_camera{Eigen::Quaterniond::Identity(), {0.025, 0, 0}};  ///< the colour camera beside the depth camera
  /// How the part rests on the turntable at the start, about its centre: the part's frame
  /// relative to standing on its own z = 0 over the centre (a second pass: TurnedOver).
  Pose rest;
  void Check() const;
};

struct ScanCapture {
  DepthFrame depth;
  ColorFrame color;           ///< empty image when colour is off
  Pose workbench_from_depth;  ///< truth
  Pose workbench_from_part;   ///< truth
};

/// Places the part and the sensor for capture k (0 .. frames, and on: it goes round again) and
/// renders the frames. The turntable turns the part about the vertical through `centre`; the hand
/// moves the sensor round it, bobbing in height and distance and aiming a little off centre.
ScanCapture CaptureScan(Simulator& sim, const ScanPath& path, int k, bool color);

/// The part turned over as an operator would turn it between two passes: upside down (half a
/// turn about x, else about y), else on a side (a quarter turn), whichever first rests stably on
/// the bench (the centroid of its volume over the hull of the vertices within half a millimetre of
/// its lowest, 2 mm inside it), lowered onto the bench with that centroid over the centre. The
/// pose is the part's frame relative to standing on its z = 0 over the centre (ScanPath::rest).
/// `why`, when given, says which turn it took.
Pose TurnedOver(const Mesh& part, std::string* why = nullptr);

/// The part set down as the scanner asked (recon::RestSuggestion), as an operator looking at its
/// picture would: with `wanted_down` (the part's frame) settled onto the face it meets
/// (SettledDown) pointing down, where it rests so (the centroid of its volume 2 mm inside the
/// hull of its foot, as TurnedOver asks); else on the part's own rest (BenchRests) nearest it.
/// Lowered onto the bench with the centroid over the centre; the pose is as TurnedOver's. `why`,
/// when given, says which it took and how far it is from the turn asked for.
Pose LaidAsAsked(const Mesh& part, const Eigen::Vector3d& wanted_down, std::string* why = nullptr);

/// Moves the part out of view and renders the empty scene from the turntable sensor.
DepthFrame CaptureEmptyScene(Simulator& sim, const ScanPath& path, int k);

}  // namespace sar::sim
