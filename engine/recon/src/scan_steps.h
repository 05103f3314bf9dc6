#pragma once
// The scanner's steps (docs/scanning.md), shared by its sources; scanner.cc runs them in order:
//   scan_segment.cc   segmentation: the bench plane, the scan region, the part's cluster
//   scan_register.cc  frame registration: ICP against the model so far, FPFH + RANSAC when that fails
//   pose_graph.cc     the keyframes' pose graph (loop closures) and its solver
//   mesh_repair.cc    Poisson meshing with the base closed, small holes, open edges
//   scan_color.cc     vertex colours from the colour frames
//   next_rest.cc      how to lay the part for the next pass
// Frames are named: "depth" is the depth sensor's frame of one view, "object" the scan's frame
// (z up from the bench, fixed by the first view that sees the part).
#include <Eigen/Core>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sar/assets/image.h"
#include "sar/recon/scanner.h"
#include "sar/registration/align.h"
#include "sar/registration/cloud.h"
#include "sar/registration/model.h"

namespace sar::recon::scan {

inline Eigen::Vector3f Transform(const Pose& p, const Eigen::Vector3f& x) {
  return (p * x.cast<double>()).cast<float>();
}
inline Eigen::Vector3f Rotate(const Pose& p, const Eigen::Vector3f& x) {
  return (p.rotation() * x.cast<double>()).cast<float>();
}

// The readings of one frame, every second pixel, in the depth frame.
struct Readings {
  std::vector<Eigen::Vector3f> points;
  std::vector<int> pixel;           ///< index into the frame
  std::vector<uint8_t> background;  ///< 1: matches the empty scene
};

// Surface points with normals (depth frame) of a keyframe, for the pose graph.
struct KeyCloud {
  std::vector<Eigen::Vector3f> points, normals;
};

// Frame to model: the surface a frame sees for the first time has no partner in the model, so
// pairs are kept only within `reach` (a coarse pass from the prediction, then a fine one).
registration::IcpOptions ScanIcp(double reach = 0.005);
registration::ModelOptions ScanModelOptions(const ScanOptions& s);
registration::AlignOptions ScanAccept(const ScanOptions& s);
/// Indices of about `target` points (voxel subsampling, the voxel grown until they fit).
std::vector<int> Subsample(const std::vector<Eigen::Vector3f>& points, int target);
/// Pose displacement over a cloud: mean |a p - b p| over every 7th point.
double MeanDisplacement(const Pose& a, const Pose& b, const std::vector<Eigen::Vector3f>& pts);

// ---- Segmentation (scan_segment.cc)

/// The bench plane in the depth frame: n . p + d is a point's height above it (the sensor on
/// the positive side).
struct BenchPlane {
  Eigen::Vector3f n = Eigen::Vector3f::UnitZ();
  float d = 0;
  float Height(const Eigen::Vector3f& p) const { return n.dot(p) + d; }
};

struct Segment {
  std::string failure;  ///< empty when the part was found; otherwise why not
  BenchPlane bench;
  std::vector<Eigen::Vector3f> points;  ///< the part's cluster (depth frame), every second pixel
  std::vector<uint16_t> depth_mm;       ///< the frame's readings of the part, full resolution (0 elsewhere)
  int part_points = 0;                  ///< nonzero readings in depth_mm
};

/// The part in one frame: the bench plane (RANSAC; near the predicted bench when there is a
/// prediction), the readings above it inside the scan region around the predicted place, their
/// Euclidean clusters (all of them with a prediction; without, the largest and those reaching
/// into the scan region placed under it).
Segment SegmentPart(const DepthFrame& frame,
                    const Readings& readings,
                    const std::vector<Eigen::Vector3f>& rays,
                    const ScanOptions& o,
                    const std::optional<Pose>& predicted_object_from_depth);

/// The object frame from the first view: z up from the bench, origin on the bench below the
/// part's centre, x along the sensor's x. Returns depth_from_object.
Pose ObjectFrameOfFirstView(const std::vector<Eigen::Vector3f>& part_points, const BenchPlane& bench);

/// The angle (degrees) between the object's z axis and the frame's bench normal under the pose.
double TiltFromBench(const Pose& object_from_depth, const BenchPlane& bench);
/// The pose set onto the bench: turned about the part's centroid (of `part_points`, depth frame)
/// so that the object's z is the bench normal, and moved along it so that z = 0 is the bench.
Pose OntoBench(const Pose& object_from_depth, const BenchPlane& bench, const std::vector<Eigen::Vector3f>& part_points);

// ---- Frame registration (scan_register.cc)

struct FrameFit {
  bool success = false;
  std::string method;  ///< "icp" or "fpfh" (the fallback)
  Pose object_from_depth;
  double inlier_fraction = 0, rmse_m = 0;
  std::string reason;  ///< why it did not register
};

/// Registers the view (depth frame, with normals) to the model so far (object frame), the part
/// standing on the bench this frame sees (`part_points`, depth frame: its readings): ICP from the
/// prediction set onto the bench, turning only about z and moving only along the bench; when that
/// fails or moves the sensor implausibly far, the feature search against `model_with_features()`
/// (built on first use), refused when it tilts the part more than max_tilt_deg off the bench,
/// set onto it and refined the same way.
FrameFit RegisterFrame(const registration::Cloud& view_in_depth,
                       const registration::Model& model,
                       const std::function<const registration::Model&()>& model_with_features,
                       const Pose& predicted_object_from_depth,
                       const BenchPlane& bench,
                       const std::vector<Eigen::Vector3f>& part_points,
                       const ScanOptions& o);

/// A later pass joined to the first.
struct PassFit {
  bool success = false;
  Pose first_from_pass;  ///< the later pass's object frame in the first's
  double overlap = 0, rmse_m = 0;
  std::string reason;  ///< why it did not join
};

/// Registers a later pass's fused surface (its object frame) to the first pass's: the feature
/// search (FPFH + RANSAC, every hypothesis refined by ICP), then ICP on the overlap, accepted when
/// pass_min_overlap of it lies within 5 mm of the first's. A part turned over often overlaps its
/// first pass only on its sides, which look the same turned about the vertical or upside down:
/// the fit turned by quarter turns about the vertical through the later surface's centre, and
/// each of those upside down (half a turn about x), is refined too, and each again from the later
/// surface's box laid centre on centre over the first's. Each fit is tried again rested on the
/// benches (the later surface's lowest points on the first's bench, and the first's on the
/// later's), ICP then keeping the height and tilt (planar).
/// Returns the accepted fits (none within 1 mm and half a degree of another), best overlap first
/// (empty: the first's reason says why).
std::vector<PassFit> RegisterPass(const SurfacePoints& first, const SurfacePoints& later, const ScanOptions& o);

// ---- Pose graph (pose_graph.cc)

struct KeyframeGraph {
  std::vector<PoseEdge> edges;     ///< consecutive keyframes first, then the loop closures
  std::vector<size_t> loop_edges;  ///< indices into edges
};

/// Edges between keyframes (object_from_depth of each, and its cloud): consecutive ones as
/// registered, and every pair that sees the part from similar directions registered directly.
KeyframeGraph BuildKeyframeGraph(const std::vector<Pose>& object_from_keyframe,
                                 const std::vector<const KeyCloud*>& clouds,
                                 const ScanOptions& o);
/// A turntable's views: every keyframe's pose (object_from_depth, z up from the bench) is the
/// first's turned about one vertical axis, through `centre` (object frame, x and y).
struct Turntable {
  bool found = false;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double worst_m = 0, worst_tilt_deg = 0;  ///< the poses' largest departures from the turn
};
/// Fits the turntable's axis to the keyframes' poses: found when the views span at least 90
/// degrees and each pose lies within `max_off_m` (at the sensor) and `max_tilt_deg` of the turn.
/// A hand-held sensor's views tilt and rise, and are not found so.
Turntable FitTurntable(const std::vector<Pose>& object_from_keyframe, double max_off_m, double max_tilt_deg);
/// The pose graph solved over the turntable's angles and its axis alone (node 0 held fixed):
/// drift that moves a view off its circle has nowhere to go.
std::vector<Pose> OptimizeTurntableGraph(const std::vector<Pose>& object_from_keyframe,
                                         const std::vector<PoseEdge>& edges,
                                         const Turntable& turntable,
                                         int iterations = 20);
/// The loop-closure edges' mean disagreement with poses `x` (point displacement over node j's cloud).
double LoopResidual(const KeyframeGraph& graph, const std::vector<Pose>& x, const std::vector<const KeyCloud*>& clouds);

// ---- Colours (scan_color.cc)

/// One registered frame's data for colouring.
struct ColorView {
  Pose object_from_depth;
  const std::vector<uint16_t>* part_depth_mm = nullptr;
  const Image* image = nullptr;
};

/// Vertex colours: the mean over the colour frames that see a vertex (its depth agrees with the
/// part's reading there), weighted by how squarely they see it; unseen vertices take their
/// neighbours' colour, and grey where none reaches.
void ColorVertices(MeshPrimitive* mesh,
                   const std::vector<ColorView>& views,
                   const PinholeCamera& depth_intrinsics,
                   const ColorCamera& camera);

// The rest for the next pass (Scanner::SuggestRest): `mesh` the pass's carved mesh (object
// frame, normals out) and `seen` its flags; `views` the pass's sensor poses (object frame) and
// `view_frames` their frame numbers in the pass (from 1, for the words); readings less than
// `bench_cut_m` above the bench are the bench's (the segmentation's cut).
RestSuggestion ChooseRest(const MeshPrimitive& mesh,
                          const std::vector<uint8_t>& seen,
                          const std::vector<Pose>& views,
                          const std::vector<int>& view_frames,
                          const PinholeCamera& k,
                          double bench_cut_m);

}  // namespace sar::recon::scan
