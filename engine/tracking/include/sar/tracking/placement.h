#pragma once
// Is the part where the step puts it? (docs/verification.md, issue #11.) One depth frame, one
// place on the assembly: the readings around where the part goes, less those the assembly so far
// explains, are what the operator has put there. The expected part is fitted from where it goes
// (ICP); when that fails, every candidate is searched for in those readings (FPFH + RANSAC + ICP).
// The verdict says which part is there, where, how sure, and what is wrong:
//   placed        the expected part, within the tolerance
//   wrong_pose    the expected part, off by more (offset, turned, not seated: the error says)
//   wrong_part    another candidate fits better
//   missing       nothing new there
//   obstructed    a hand (readings well above where the part's top would be) hides the place
//   unknown       something is there that is none of the candidates
// PCL stays in the registration module's sources.

#include <memory>
#include <string>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/registration/align.h"
#include "sar/registration/model.h"
#include "sar/sensing/frames.h"

namespace sar::tracking {

struct PlacementOptions {
  double margin_m = 0.03;      ///< the readings looked at: the part's box where it goes, grown by this
  double above_m = 0.25;       ///<   and up to this far above its top (a hand)
  double floor_m = 0.003;      ///< readings lower than the part's bottom plus this belong to what it stands on
  double explained_m = 0.004;  ///< a reading this near the assembly so far is the assembly's
  double hand_above_m = 0.02;  ///< a reading this far above the part's top (found, or where it would be): a hand
  int min_points = 30;         ///< fewer new readings per frame: nothing there
  /// Fewer that no part fits: stray readings, not something unknown (a 50 x 25 mm block gives
  /// 420 a frame, the 28 mm bearing 180, the mixed pixels round the gearbox's shaft up to 30).
  int min_unknown_points = 60;
  int min_hand_points = 30;  ///< this many readings of a hand per frame over the part: the place is obstructed
  /// Over the part: above its footprint where it goes, grown this much. A hand elsewhere in the
  /// place is not (it is leaving), and its readings are left out.
  double hand_margin_m = 0.01;
  /// Frames with a hand over the place are left out of the pool while at least this many are
  /// clear of it (0.13 s at 30 fps); with fewer, the hand counts.
  int min_clear_frames = 4;
  /// Since when a part placed has been there: a frame left out for a hand over the part shows it
  /// there when the share of its readings (those below the part's top plus `held_above_m`)
  /// within `held_near_m` of the part found is no more than `held_slack` under the pooled
  /// frames' share.
  double held_above_m = 0.005, held_near_m = 0.0025, held_slack = 0.1;
  double min_inlier_fraction = 0.6;  ///< of the new readings near the part (hand left out), to accept a fit
  double min_coverage = 0.6;         ///< of the part's surface facing the sensor, to accept a fit
  /// Of the new readings below a hand, the share the fitted part must explain (within 5 mm):
  /// less, and something else is there too (an unknown object the part was fitted onto).
  double min_explained = 0.8;
  /// A part found by the search (not from where it goes) must be this sure (inliers x coverage)
  /// to be named: the shaft where the bearing goes scores 0.89-0.91, the shaft fitted askew onto
  /// a block 0.60.
  double min_search_confidence = 0.75;
  /// A part with lookalike turns is placed only when the turn found explains this much more of
  /// the readings than the next best: the demo cover's right turn explains 0.98-0.99 of them,
  /// its wrong ones 0.93-0.95, and two wrong ones differ by under 0.01.
  double min_turn_margin = 0.015;
  registration::IcpOptions icp;       ///< from where the part goes
  registration::AlignOptions search;  ///< when that fails: for each candidate
  registration::IcpOptions search_refine;
  PlacementOptions();
};

/// How a part looks the same when turned about its vertical (its model's z axis through the
/// middle of its box): not at all (1), every 360/n degrees (n), or at every angle (0: a bearing,
/// a plain bolt). A turn it cannot show is no error, and is reported as one it cannot tell.
/// `lookalike_deg`: turns that move most of its surface nowhere but move a feature (a cover
/// whose breather is off the middle, turned a quarter): a fit from where the part goes settles
/// on either, so the check tries each.
struct TurnSymmetry {
  int order = 1;
  std::vector<double> lookalike_deg;
  bool continuous() const { return order == 0; }
};
/// Found from the model itself. A turn is the same part when the model turned by it lies on
/// itself: the mean distance of its points to the model's surface under `tolerance_m` (a depth
/// sensor cannot show less than half a millimetre), and under 1 % of them farther than 4 mm (no
/// feature a sensor sees moves). The largest such n up to 36; continuous when turns of 7, 13
/// and 29 degrees are the same. A turn by k 360/n (n up to 12) that passes the first test and
/// fails the second is a lookalike.
TurnSymmetry FindTurnSymmetry(const registration::Model& model, double tolerance_m = 0.0005);

/// A part that might be at the place: the expected one first, then those it could be mistaken for.
struct PlacementCandidate {
  std::string name;
  std::shared_ptr<const registration::Model> model;
  TurnSymmetry symmetry;  ///< FindTurnSymmetry(*model), by whoever makes the candidate
};

/// Something already on the bench whose readings are not the part's: the assembly so far.
struct KnownSurface {
  std::shared_ptr<const registration::Model> model;
  Pose workbench_from_model;
};

struct PlacementReading {
  enum class Verdict { kPlaced, kWrongPose, kWrongPart, kMissing, kObstructed, kUnknown };
  Verdict verdict = Verdict::kMissing;
  std::string part;          ///< the candidate found (kPlaced, kWrongPose, kWrongPart)
  Pose workbench_from_part;  ///< where it was found
  /// The found pose against where the part goes, in the target's frame: offset (x, y, z; z > 0 is
  /// raised) and angle.
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
  double angle_deg = 0;   ///< less the turns the part's symmetry cannot show
  double tilt_deg = 0;    ///< of its vertical
  double confidence = 0;  ///< inlier fraction x coverage of the fit
  double inlier_fraction = 0, coverage = 0, rmse_m = 0;
  double explained = 0;  ///< of the new readings below a hand, the share the found part explains
  /// For a part with lookalike turns: how much more of them the turn found explains than the
  /// next best (1 for other parts).
  double turn_margin = 1;
  int frames = 0;  ///< pooled frames used (those clear of a hand, when enough are)
  /// The reading holds from then on: the oldest frame used, or for a part placed, the oldest of
  /// the newest frames that all show it there (those with a hand over it included).
  double first_frame_s = 0;
  int new_points = 0;     ///< readings at the place the assembly does not explain (hand included), frames used
  int hand_points = 0;    ///< of them, well above the found part's top (or where the expected one's would be)
  bool searched = false;  ///< the fit from the target failed and the candidates were searched for
  std::string reason;     ///< in words, for the log
  double seconds = 0;
};
const char* ToString(PlacementReading::Verdict verdict);

class PlacementCheck {
 public:
  PlacementCheck(const PinholeCamera& depth_intrinsics,
                 const Pose& workbench_from_depth,
                 PlacementOptions options = {});
  /// Checks `candidates[0]` at `workbench_from_target` in the readings of `frames` pooled (the
  /// last frames while nothing moved: one frame of a small part tilts it by several degrees).
  /// `within_m` and `within_rad`: how near counts as placed. `assembly`: what already stands
  /// there. `search`: whether to search for the candidates when the fit from the target fails
  /// (costly; the caller may do it less often than every frame). `last`: the last reading at
  /// this place; another candidate it found is fitted again from where it was, so a wrong part
  /// stays named between searches (and its top is not read as a hand).
  PlacementReading Check(const std::vector<const DepthFrame*>& frames,
                         const std::vector<PlacementCandidate>& candidates,
                         const Pose& workbench_from_target,
                         double within_m,
                         double within_rad,
                         const std::vector<KnownSurface>& assembly,
                         bool search = true,
                         const PlacementReading* last = nullptr) const;

 private:
  PinholeCamera k_;
  Pose workbench_from_depth_;
  PlacementOptions o_;
  std::vector<Eigen::Vector3f> rays_;  ///< per pixel, depth frame, z = 1
};

}  // namespace sar::tracking
