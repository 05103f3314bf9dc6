#pragma once
// Which parts are on the bench, and where? (docs/recognition.md, issue #11.) One depth frame, the
// whole bench: the readings above the bench and in front of the bench as it was set up (bins,
// fixture: a background frame) are split into objects (Euclidean clusters); in each object the
// known parts are searched for (FPFH + RANSAC + ICP, each part's fit scored on the readings
// near it), the one that explains the most readings is taken and its readings removed, and the
// search goes on in what is left: a bearing pressed onto the housing is one object of two parts.
// What no part fits is an unknown object (a tool, a hand). A part two parts fit about as well is
// ambiguous, named by both and by neither. PCL stays in the registration module's sources.

#include <memory>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/registration/align.h"
#include "sar/registration/model.h"
#include "sar/sensing/frames.h"
#include "sar/tracking/placement.h"

namespace sar::tracking {

struct RecognitionOptions {
  /// Readings lower than this above the bench (z = 0) are the bench's.
  double bench_above_m = 0.002;
  /// Readings less than this in front of the background's are the background's, and less than
  /// `background_sigmas` of the pixel's noise in the difference (BenchRecognizer::Foreground).
  /// A 4 mm plate lying flat (a bracket's leg) stands clear of the bench at 1.2 m only in the
  /// mean of half a second of frames (sar::StillDepth): a single frame's noise there is 2-3 mm,
  /// in steps of 4 mm.
  double background_m = 0.0025;
  double background_sigmas = 3;
  double background_edge_m = 0.01;  ///< a jump this big to a neighbour is a depth edge of the background (a bin's wall)
  double voxel_m = 0.0025;          ///< the readings thinned to one per voxel of this size
  double cluster_m = 0.012;         ///< readings this near each other are one object
  int min_object_points = 25;       ///< thinned readings: fewer make no object (noise, mixed pixels)
  /// A cluster of fewer than an object's readings but at least this many is a crumb: searched
  /// for no part by itself, but joined to the objects near it when they are searched again as
  /// one (`merge_m`), so the pieces of a part the sensor reads little between come together.
  int min_crumb_points = 6;
  double normal_radius_m = 0.01;
  /// An object no part fits is reported as unknown only with this many thinned readings, filling
  /// at least `min_unknown_fill` of its box seen from above (in voxels): fewer, or spread thinner,
  /// are stray readings (the sensor's noise over the bench reads as flat, sparse patches).
  int min_unknown_points = 60;
  double min_unknown_fill = 0.15;
  /// A part searched for as it rests (a bracket lying on its side) and found by no start from the
  /// readings' middle is also placed with either end at theirs, where it is longer than they are
  /// by this much along their long side: part of it is hidden, and its middle is not over theirs.
  double rest_shift_m = 0.008;
  /// A part is searched for in an object only when its smallest side is at most the object's
  /// largest extent plus this (a housing is not looked for in a bolt).
  double size_slack_m = 0.015;
  /// A fit names a part when inlier fraction x coverage (of the part's surface facing the sensor)
  /// reaches this.
  double min_confidence = 0.55;
  /// A fit that explains all of its object but 5 %, with no reading beside it and none of it
  /// seen through, names the part from this confidence.
  double min_whole_confidence = 0.45;
  /// Under this, the best fit is unsure: the parts not found by their ISS keypoints, or found
  /// unsure, are searched for again by all their points (KnownPart::dense).
  double sure_confidence = 0.8;
  /// Another part whose fit explains most of the same readings with a confidence within this of
  /// the best one's makes the object ambiguous.
  double min_margin = 0.08;
  double explained_m = 0.005;  ///< a reading this near a fitted part is the part's
  /// A fit is the part only if few readings it does not explain lie beside it (within this of its
  /// box, as high as it: not what it stands on, nor a hand over it): at most `max_beside` of the
  /// readings it explains. More, and it is a piece of something bigger (a bolt fitted into a
  /// screwdriver's blade, a bracket onto the rim of a mug).
  double beside_m = 0.01;
  double max_beside = 0.05;
  /// Where the background stands above the bench (a bin), a reading at most this above its
  /// lowest in its cell (`support_cell_m`), or this near its highest, is the ground, no part's:
  /// a bin's floor read a little high where a part shades it, a wall's top. It makes no object.
  double ground_m = 0.003;
  /// The parts found in an object must explain all of it but this share (a hand over them left
  /// out): else they are pieces of something bigger, and the object is unknown.
  double max_unexplained = 0.25;
  /// ... unless the part's fit is complete in itself: this much of the part's visible surface
  /// there is read (coverage) and as much of its readings lie on it (inliers). What else the
  /// object holds is then something the part lies against (a bin's wall, a part under it).
  double complete_fit = 0.95;
  /// A part with lookalike turns (TurnSymmetry) is known the right way round only when the turn
  /// kept explains this much more of its readings than the next best.
  double min_turn_margin = 0.015;
  /// Objects nearer each other than this are searched for again as one (a part the split cut in
  /// two where the sensor read nothing between: a shaft's rod and its gear), and kept as one
  /// when that explains more of them, or as much with fewer parts.
  double merge_m = 0.025;
  /// Pieces of which nothing was found surely (crumbs, stray readings, parts under
  /// `sure_confidence`) are grouped from this far apart, three or more no bigger than a part.
  double weak_merge_m = 0.05;
  int max_parts_per_object = 4;  ///< parts searched for in one object, one after the other
  /// A part stands on something: its lowest point at most `support_above_m` above the bench or
  /// the background within its footprint (grown by `beside_m`: a bin's floor, the fixture), and
  /// at most `support_below_m` under it, or on a part found before in its object. A fit
  /// floating higher is not taken: a finger over a part is a bolt-sized cylinder, and no bolt
  /// floats.
  double support_above_m = 0.015, support_below_m = 0.01;
  double support_cell_m = 0.005;  ///< the background's heights, kept per cell of this size
  /// Free space: where a fitted part faces the sensor, the sensor must not read past it. A
  /// point of it is seen through when every reading of the 3 x 3 pixels round it lies more than
  /// `seen_through_m` behind it; a fit with more than `max_seen_through` of its points facing the
  /// sensor seen through is not the part (a cover fitted onto a smaller carton: the bench is
  /// read where its rim would be).
  double seen_through_m = 0.008;
  double max_seen_through = 0.05;
  /// A fit whose readings lie further from it than this (the RMSE of its inliers) is not the part:
  /// right fits on the twin have 1.2-2.4 mm (the bearing 1.2-1.5, the housing 2.3), the bearing
  /// fitted into a bolt's head or a bracket's gusset 2.7.
  double max_rmse_m = 0.0025;
  registration::AlignOptions search;
  registration::IcpOptions refine;
  RecognitionOptions();
};

/// A part the recognizer knows: its model (the whole surface: a part may lie any way up) and how
/// it looks the same when turned (FindTurnSymmetry).
struct KnownPart {
  std::string name;
  std::shared_ptr<const registration::Model> model;
  TurnSymmetry symmetry;
  /// Optional: the same surface with keypoints one per voxel, searched for in an object where
  /// no part was found with `model`'s (ISS) keypoints, or none surely
  /// (RecognitionOptions::sure_confidence): a few dozen readings of a small plain part (a bearing
  /// on its side, a flat bracket) have too few salient points.
  std::shared_ptr<const registration::Model> dense;
  /// The ways it can lie on a flat bench, most likely first: each the direction in the model's
  /// frame that points down (FindRests).
  std::vector<Eigen::Vector3d> rests;
};

/// The ways a part can lie on a flat bench: the down directions (model frame) in which the
/// height of its centre over the bench is least, each against all directions within 8 degrees,
/// with the share of all directions that roll down into it (how often a dropped part lands so)
/// at least `min_share`, most likely first. The centre is the surface's, near enough the mass's
/// for a part of one material.
std::vector<Eigen::Vector3d> FindRests(const registration::Model& model, double min_share = 0.03);

/// A part ready to be recognised: its whole surface sampled (it may lie any way up), with ISS
/// keypoints (`model`) and one per voxel (`dense`), and its symmetry (FindTurnSymmetry).
/// InputError when the mesh has no faces.
KnownPart PrepareKnownPart(const std::string& name, const Mesh& mesh, const std::string& cache_dir = "");

/// One object on the bench, or one part of it.
struct RecognizedObject {
  enum class Kind {
    kPart,       ///< a known part: `part`, `workbench_from_part`, `confidence`
    kAmbiguous,  ///< two parts fit about as well: `part` and `runner_up` (neither is taken)
    kUnknown,    ///< no known part fits: a tool, a hand, something new
  };
  Kind kind = Kind::kUnknown;
  std::string part;
  Pose workbench_from_part;
  double confidence = 0;  ///< inlier fraction x coverage of the fit
  double inlier_fraction = 0, coverage = 0, rmse_m = 0;
  /// The next best part on the same readings and its confidence ("" and 0: none fits them).
  std::string runner_up;
  double runner_up_confidence = 0;
  /// The turn about the part's axis cannot be told (a part of continuous or n-fold symmetry):
  /// the pose's turn is one of those that look the same.
  bool turn_ambiguous = false;
  int points = 0;           ///< thinned readings it explains (a part) or has (unknown)
  Eigen::AlignedBox3d box;  ///< of its readings, workbench frame
  std::string reason;       ///< in words: what was found, or why nothing was
};
const char* ToString(RecognizedObject::Kind kind);

struct BenchRecognition {
  std::vector<RecognizedObject> objects;
  int clusters = 0;           ///< objects found by the split, before parts were searched for
  int foreground_points = 0;  ///< thinned readings above the bench and in front of the background
  double segment_s = 0;       ///< the readings to objects
  double search_s = 0;        ///< the parts searched for in them
  double decide_s = 0;        ///< which part each is, the ambiguous and the unknown
};

class BenchRecognizer {
 public:
  /// `parts`: what may be on the bench. InputError when a part has no model.
  BenchRecognizer(const PinholeCamera& depth_intrinsics,
                  const Pose& workbench_from_depth,
                  std::vector<KnownPart> parts,
                  RecognitionOptions options = {});
  /// The bench as set up, with no parts on it (bins, fixture): the per-pixel median of `frames`
  /// (at a depth edge of it, the nearest in the pixel's 3 x 3 neighbourhood), and each pixel's
  /// noise (their median absolute deviation). A second of frames (30) is plenty. Without one,
  /// only the bench's plane is taken away.
  void SetBackground(const std::vector<const DepthFrame*>& frames);
  /// `frame`: the mean of `pooled` frames of the still bench (sar::StillDepth), or one frame.
  BenchRecognition Recognize(const DepthFrame& frame, int pooled = 1) const;
  /// The readings above the bench and in front of the background, not the ground
  /// (RecognitionOptions::ground_m), thinned to one per voxel: what Recognize splits into
  /// objects (workbench frame).
  std::vector<Eigen::Vector3f> Foreground(const DepthFrame& frame, int pooled = 1) const;
  const RecognitionOptions& options() const { return o_; }
  Eigen::Vector3f viewpoint() const { return workbench_from_depth_.translation().cast<float>(); }
  const std::vector<KnownPart>& parts() const { return parts_; }

 private:
  PinholeCamera k_;
  Pose workbench_from_depth_;
  std::vector<KnownPart> parts_;
  RecognitionOptions o_;
  std::vector<Eigen::Vector3f> rays_;  ///< per pixel, depth frame, z = 1
  std::vector<uint16_t> background_mm_;
  std::vector<float> sigma_mm_;  ///< per pixel, the noise of one frame's reading
  int background_frames_ = 0;
  /// The background's lowest and highest reading per cell of the bench (workbench x, y), from
  /// `support_origin_` (what a part can stand on; empty without a background).
  std::vector<float> support_lo_, support_hi_;
  Eigen::Vector2d support_origin_ = Eigen::Vector2d::Zero();
  int support_w_ = 0, support_h_ = 0;
  /// Whether a reading (workbench frame) is the ground (RecognitionOptions::ground_m).
  bool OnGround(const Eigen::Vector3f& p) const;
};

}  // namespace sar::tracking
