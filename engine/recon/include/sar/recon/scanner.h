#pragma once
// Scanning a part into a mesh (docs/scanning.md): depth (+ colour) frames of a part turned on a
// turntable or seen by a hand-held sensor are segmented (the bench plane by RANSAC, the scan
// region, the part's Euclidean cluster, optionally an empty-scene scan subtracted), registered
// frame to model (ICP against the surface scanned so far, FPFH + RANSAC when that fails), refined
// by a pose graph over keyframes (so a full turn closes), fused into a TSDF and meshed (Poisson,
// watertight, with vertex colours). PCL and OpenCV stay in the sources.
#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/recon/fusion.h"
#include "sar/sensing/frames.h"

namespace sar {
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::recon {

struct ScanOptions {
  FusionOptions fusion;                   ///< its region is the scan region (object frame: z up from the bench)
  double plane_distance_m = 0.006;        ///< RANSAC: readings this close to the bench plane are the bench
  double cluster_tolerance_m = 0.008;     ///< Euclidean clustering: neighbours closer than this are one cluster
  int min_cluster_points = 200;           ///< smaller clusters are noise (subsampled points, every 2nd pixel)
  double background_tolerance_m = 0.012;  ///< a reading this close to the empty scene's is background
  int registration_points = 2500;         ///< each frame's cloud for ICP is downsampled to about this many
  double min_inlier_fraction = 0.55;      ///< a frame registers when this much of it lies within 5 mm of the model
  double max_rmse_m = 0.003;              ///<   with at most this RMS error
  double max_step_deg = 25, max_step_m = 0.05;  ///< ICP may move the sensor this far from the prediction
  /// The part stands on the bench through the scan: a fit that tilts the object's z from the
  /// frame's bench normal by more than this is wrong; within it, the pose is set onto the bench
  /// (z along its normal, z = 0 on it) before it is kept.
  double max_tilt_deg = 10;
  /// A view whose surfaces leave a motion weakly constrained (a tower of cylinders turning about
  /// its axis): ICP keeps the prediction along it (IcpOptions::min_eigen_ratio).
  double min_eigen_ratio = 0.05;
  int max_lost_frames = 4;  ///< this many frames in a row that do not register: tracking lost, the scan stops
  int min_frames = 8;       ///< fewer registered frames: nothing to mesh
  double keyframe_deg = 8, keyframe_m = 0.1;  ///< a new keyframe after the sensor has moved this far
  double model_voxel_m = 0.002;               ///< the registration model (scanned surface) is kept one point per voxel
  /// Keyframes whose views differ less than this are registered to each other. Farther pairs share
  /// less surface and their fits slide (docs/scanning.md, step 4): 40 degrees left the motor's
  /// frames up to 4 mm off at its corners.
  double loop_max_deg = 20;
  /// A pass whose chained views all lie within this (at the sensor) and a degree of one turn
  /// about a vertical axis was turned on a turntable: its pose graph is solved over the turn's
  /// angles and axis alone, so drift cannot move a view off the circle (0: never).
  double turntable_max_off_m = 0.01;
  double min_coverage_deg = 300;  ///< views around the part spanning less: the scan is incomplete
  int poisson_depth = 8;          ///< octree depth of the Poisson reconstruction
  bool fill_base = true;          ///< Poisson: the part stands on the bench: close its base on the bench plane
  /// The delivered mesh: false, the fused surface closed by the free space the views saw (it
  /// invents nothing where a view saw through, and marks what it guessed); true, Poisson's
  /// reconstruction of the fused surface (smoother, but it fills the whole shadow of the part
  /// from above and smooths over what no view saw).
  bool poisson = false;
  CarveOptions carve;  ///< the free space (not poisson)
  /// A later pass (the part turned over) is joined to the first when this much of its fused
  /// surface lies within 5 mm of the first's (they overlap where both passes saw the sides).
  double pass_min_overlap = 0.3;
  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<ScanOptions>& Table();
  bool IsValid(std::string* why) const;  ///< false with the first field out of range, named
  void Check() const;
};

/// How one frame went.
struct ScanFrame {
  uint64_t index = 0;
  bool registered = false;
  bool keyframe = false;
  int pass = 0;        ///< 0 for the first pass, 1 after the part was turned over (Scanner::NextPass)
  std::string method;  ///< "first", "icp", "fpfh" (the fallback), or empty
  double inlier_fraction = 0, rmse_m = 0;
  int part_points = 0;     ///< readings kept as the part
  Pose object_from_depth;  ///< the sensor in the object frame (refined after Finish)
  std::string reason;      ///< why not registered
};

/// How a scan ended.
enum class ScanOutcome {
  kComplete,      ///< meshed, and the views went all the way round
  kPartlySeen,    ///< meshed, but the views leave part of the way round unseen
  kTrackingLost,  ///< meshed from the frames before tracking was lost
  kNoPart,        ///< no frame saw a part on the bench: nothing meshed
  kTooFewFrames,  ///< fewer than min_frames registered: nothing meshed
};
const char* ToString(ScanOutcome outcome);

struct ScanResult {
  ScanOutcome outcome = ScanOutcome::kNoPart;
  bool complete = false;          ///< outcome == kComplete
  std::string reason;             ///< why not complete, in words
  std::vector<ScanFrame> frames;  ///< every frame given, with the refined poses
  SurfacePoints surface;          ///< fused surface (object frame), one point per voxel
  Mesh tsdf_mesh;                 ///< the fused field's zero level (marching tetrahedra): open where unseen
  Mesh mesh;                      ///< the delivered mesh (carved, or Poisson's), vertex colours when colour was given
  bool watertight = false;        ///< every edge of the mesh shared by exactly two faces
  std::vector<uint8_t> seen;      ///< per vertex of the carved mesh: 1 seen, 0 guessed (empty for Poisson)
  size_t empty_voxels = 0, unseen_voxels = 0;  ///< of the carved mesh's grid, outside the field's band
  /// Everything above is in the stated frame (FindStatedFrame) of the mesh; `frame_ambiguous`
  /// says what its rule could not decide on this part, if anything.
  std::string frame_ambiguous;
  /// How each later pass joined the first (one entry per pass after the first).
  struct PassJoin {
    bool joined = false;
    std::string reason;  ///< why not
    double overlap = 0;  ///< of its fused surface, the share within 5 mm of the first pass's
    double rmse_m = 0;
    /// Of both passes' fused surface points, the share a view of the other pass read more than
    /// 3 mm past (looking at it within 70 degrees of its normal), or that lies under the other
    /// pass's bench: of the fits that hold, the one least at odds with what the other pass saw
    /// empty is taken. `fits`: how many fits held.
    double seen_through = 0;
    int fits = 0;
    Pose first_from_pass;  ///< the fit taken: this pass's object frame in the first's (before the stated frame)
  };
  std::vector<PassJoin> joins;
  int passes = 1;  ///< passes meshed together
  int keyframes = 0, loop_edges = 0, fallbacks = 0;
  int turntable_passes = 0;  ///< passes found turned about one axis (ScanOptions::turntable_max_off_m)
  double coverage_deg = 0;   ///< of the views around the object's vertical axis
  double loop_residual_before_m =
      0;  ///< loop-closure edges' disagreement with the chained poses (mean point displacement)
  double loop_residual_after_m = 0;  ///<   and after the pose graph
  double register_s = 0, graph_s = 0, integrate_s = 0, surface_s = 0, mesh_s = 0,
         color_s = 0;  ///< surface_s: marching tetrahedra
};

/// The colour camera of an RGB-D sensor, fixed to its depth sensor.
struct ColorCamera {
  PinholeCamera intrinsics;
  Pose depth_from_camera;
};

/// How to set the part down for the next pass (Scanner::SuggestRest): of the turns an operator
/// is asked for (upside down, or onto one of the four sides of its shadow from above, each
/// settled onto the nearest rest of the part as scanned: BenchRests of the pass's carved mesh),
/// the one in which the pass's own views (the turntable's ring, or the hand's) would see most of
/// what the pass guessed; within 3 points of it, upside down first, then the side more drops
/// land on (docs/scanning.md, "Two passes").
struct RestSuggestion {
  bool ok = false;
  std::string reason;  ///< why there is none
  /// The direction of the pass's object frame that goes down, onto the bench (settled onto the
  /// face it stands on).
  Eigen::Vector3d down = -Eigen::Vector3d::UnitZ();
  double share = 0;          ///< of drops, the share that land on the rest it settles on (0: none near)
  double guessed_shown = 0;  ///< of the pass's guessed surface (by area), the share its views would see laid so
  std::string words;         ///< how to lay it, in words for the operator
  Mesh laid;                 ///< the pass's mesh laid so: seen grey, guessed magenta (a picture for the operator)
  struct Candidate {
    Eigen::Vector3d down;
    double share = 0, guessed_shown = 0;
  };
  std::vector<Candidate> candidates;  ///< every turn weighed: upside down, then the four sides
};

class Scanner {
 public:
  Scanner(const PinholeCamera& depth_intrinsics, ScanOptions options);
  ~Scanner();
  /// Frames of the empty scene from where the sensor stands (a turntable scan): readings that
  /// match them are background. Call before the first Add.
  void AddBackground(const DepthFrame& empty_scene);
  void SetColorCamera(const ColorCamera& camera);
  /// Segments and registers one frame. The first frame that sees the part fixes the object frame
  /// (origin on the bench below the part, z up); frames before it are kept unregistered with the
  /// reason "no part in view: ...". After tracking is lost (lost() true) frames are refused.
  const ScanFrame& Add(const DepthFrame& depth, const ColorFrame* color = nullptr);
  /// Ends the pass: the part has been turned over (or moved to rest on another face), and the
  /// frames that follow are a new pass with its own object frame and model, fixed by its first
  /// view of the part. Finish registers each later pass to the first (a global search over the
  /// fused surfaces, then ICP) and fuses them into one model, so the underside is seen, not
  /// guessed.
  void NextPass();
  /// How to lay the part for the next pass (call before NextPass): the current pass is fused and
  /// carved on its own (its chained poses; about a second) and its rests weighed. Not ok with
  /// the reason when the pass registered too few frames or the scan keeps no free space (poisson).
  RestSuggestion SuggestRest() const;
  /// Tracking was lost in the current pass: its frames are refused until NextPass.
  bool lost() const;
  const std::vector<ScanFrame>& frames() const;
  /// Pose graph, fusion, meshing, colours. The outcome says how it ended: with no part seen or
  /// fewer than min_frames registered frames nothing is meshed; a scan that stopped (tracking
  /// lost) or whose views leave part of the way round unseen is meshed and marked incomplete.
  ScanResult Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The scan's stated frame (docs/scanning.md, "The scan frame") of a mesh standing on the plane
/// z = 0 of its frame (the support): z along the support's normal, the origin on the support at
/// the centroid of the mesh's shadow from above (cells of `cell_m`), x along the shadow's long
/// axis (its largest second moment), pointing to where the part's bulk lies (the centroid of the
/// volume under its top off the shadow's, by 0.02 sigma at least), else to the shadow's longer
/// tail (its third moment, 0.05 sigma^3 at least), else the same along y = z x x; else the mesh
/// frame's x. The same rule on a scan and on the true part placed where it stood gives the scan
/// frame's own error.
struct StatedFrame {
  Pose mesh_from_stated;  ///< the stated frame in the mesh's frame (identity when nothing is there)
  double area_m2 = 0;     ///< of the shadow
  std::string ambiguous;  ///< empty; or what the rule could not decide, and what it took instead
};
StatedFrame FindStatedFrame(const MeshPrimitive& mesh, double cell_m = 0.0005);

/// The surface with points on the plane z = base_z under the part's footprint (its shadow from
/// above, 2 mm cells, gaps closed, holes filled), normals down: the base a part standing on the
/// bench hides.
SurfacePoints WithBase(const SurfacePoints& surface, float base_z);

/// Poisson reconstruction (PCL) of oriented surface points; with `base_z`, points on the plane
/// z = base_z under the part's footprint close its base first. Vertex normals included.
MeshPrimitive PoissonMesh(const SurfacePoints& surface, int depth, std::optional<float> base_z);

/// Closes holes bounded by at most `max_edges` edges with a fan of triangles; the number closed.
int CloseSmallHoles(MeshPrimitive* mesh, int max_edges);

/// Edges of a triangle mesh (by vertex index) not shared by exactly two faces: 0 for a watertight mesh.
size_t OpenEdges(const MeshPrimitive& mesh);

/// A relative-pose graph over poses (world_from_node), node 0 held fixed: Gauss-Newton on SE(3)
/// with edges i_from_j = node_i^-1 node_j, each with a weight. An edge's error is measured where
/// it matters: the displacement of `anchor` (a point of node j's frame, e.g. the part's centre)
/// and the rotation times `lever_m`.
struct PoseEdge {
  int i = 0, j = 0;
  Pose i_from_j;
  double weight = 1;
  Eigen::Vector3d anchor = Eigen::Vector3d::Zero();
  double lever_m = 0.05;
};
std::vector<Pose> OptimizePoseGraph(std::vector<Pose> nodes, const std::vector<PoseEdge>& edges, int iterations = 20);

}  // namespace sar::recon
