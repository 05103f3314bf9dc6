#pragma once
// Touches on projected buttons, read from the depth sensor (docs/teaching.md, "Touch").
//
// A region is a box standing on the bench over a projected button or strip: its footprint is the
// button, its height a band above the bench (min_height_m .. max_height_m) where a fingertip is
// and the bench's own noise is not. Each frame, the depth pixels that can see into a region are
// back-projected to the workbench frame; a pixel counts when its point lies inside the box and in
// front of the bench as learnt by a per-pixel background model (mean and spread of the empty
// bench over a few frames), so sensor noise alone does not add up to a touch.
//
// Per region a state machine turns counts into events:
//   idle -> entering (>= min_points) -> dwelling (held still for dwell_s) -> fired (one event)
//        -> waiting for release (< release_points for release_s) -> idle.
// Dropping below release_points while entering or dwelling cancels; a centroid moving faster
// than max_speed_m_s (a hand passing over) restarts the dwell. A region whose guard ring (the
// band around its box) shows a palm, a forearm or a part lying on it is covered: that is no
// touch, and a touch in progress ends. On a button the fingertip must lie on it: its pad (the
// finger fitted as a capsule resting on the bench) is at most max_tip_outside_m outside the
// box, or the dwell restarts (a fingertip on the bench beside it). A strip reports the fraction along
// its long side where the finger is, first when the dwell completes and then whenever it moves.

#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "sar/camera/pinhole.h"
#include "sar/core/pose.h"
#include "sar/sensing/frames.h"

namespace sar {
class YamlNode;
template <class T>
class OptionTable;
}  // namespace sar

namespace sar::touch {

struct TouchOptions {
  // The seed used 20 points; on the simulated Kinect-class sensor 1.05 m above the bench a
  // fingertip on a 15 mm button gives 6 to 40 points (median 19) and sensor noise 0 in ten
  // minutes (touch/touch_test), so 5 keeps small buttons working with a wide margin.
  int min_points = 5;               ///< points in a region for a touch
  int release_points = 2;           ///< fewer than this: the finger has left (hysteresis)
  double dwell_s = 0.25;            ///< held this long before a button fires
  double dwell_play_pause_s = 0.5;  ///< the play/pause button's dwell (the seed's)
  double release_s = 0.1;           ///< absent this long before a fired region can fire again
  double min_height_m = 0.006;      ///< the box starts this far above the bench (above its noise)
  double margin_m = 0.003;          ///< the box's footprint: the button grown by this on every side
  double max_height_m = 0.04;       ///< and ends here: a hand higher up (or an arm reaching past) is not touching
  /// On a strip, a touch reaches down: its third-lowest reading in the box lies below this. A
  /// forearm lying across a strip fills the box's top 2.3-4 cm (its sides curve away below); a
  /// fingertip comes down to the bench's noise. (Buttons: their guard ring decides.)
  double max_contact_height_m = 0.02;
  /// On a button, the fingertip lies on it: the pad, where a finger of pad_finger_radius_m
  /// resting on the bench fits the readings of the box and its guard ring best, is at most this
  /// far outside the box. A fingertip down on the bench beside a button leans its body or its
  /// side into the box. (5 mm with the outline's estimate, before the fit: docs/teaching.md.)
  double max_tip_outside_m = 0.003;
  /// The finger the pad's estimate fits: fingertips of 6-10 mm radius are found with it.
  double pad_finger_radius_m = 0.008;
  double max_speed_m_s = 0.15;      ///< a centroid moving faster across the bench (smoothed) restarts the dwell
  int background_frames = 20;       ///< frames of the empty bench for the background model
  double background_sigmas = 4.0;   ///< a point counts if nearer than the background by this many sigmas
  double background_min_m = 0.006;  ///< and by at least this much
  double seek_step = 0.02;  ///< a strip reports a new fraction when it moves by this much (a still finger wanders ~1 %)
  // Not a fingertip: a palm, a forearm or a part in the band around a region (the guard ring,
  // this wide) covers the region. A finger comes in from one side and is narrow; these lie on
  // several sides, or are wide.
  double guard_m = 0.025;             ///< width of the ring around the region's box (0: no ring)
  double max_cover_arc_deg = 300;     ///< the ring's points seen from the touch span more: covered
  double max_finger_width_m = 0.03;   ///< or what lies in the ring is wider across (p5-p95): covered
  double min_finger_width_m = 0.008;  ///< or narrower, and 3 x the region's points: an arm's side
  double finger_girth_m = 0.013;      ///< ring points nearer the touch are the finger's own (radius up to 10 mm)
  // Flying pixels: where the sensor's window straddles a depth jump (a finger's edge) it reads
  // a depth between the two sides (Mallick et al. 2014). Such a reading has few neighbours at
  // its depth; it is dropped, as depth pipelines' speckle or flying-pixel filters drop them.
  int flying_pixel_neighbours = 3;  ///< a reading needs this many of its 8 neighbours near its depth (0: off)
  double flying_pixel_m = 0.01;     ///< near: within this at 1 m (scaled by z^2, as the sensor's resolution)

  /// Every field once: its key, its range, the rules between fields (sar/core/options.h).
  static const OptionTable<TouchOptions>& Table();
  /// False with the first field out of its range (named, with the range) or broken rule.
  bool IsValid(std::string* why) const;
  void Check() const;
};

/// Reads options from a YAML map (keys as the fields above); unknown keys are errors.
TouchOptions LoadTouchOptions(const YamlNode& node);

struct Region {
  enum class Kind { kButton, kStrip } kind = Kind::kButton;
  std::string name;
  Pose workbench_from_region;             ///< centre of the footprint on the bench, z up
  Eigen::Vector2d size_m = {0.03, 0.03};  ///< footprint (x, y); a strip's axis is its longer side
  double dwell_s = -1;                    ///< < 0: the options' dwell
};

enum class RegionState { kIdle, kEntering, kDwelling, kFired, kWaitingRelease };
const char* ToString(RegionState state);

struct TouchEvent {
  enum class Kind { kPress, kSeek } kind = Kind::kPress;
  std::string region;
  double time_s = 0;
  double fraction = 0;  ///< strips: 0 at the start of the axis (-x or -y end), 1 at the other
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< workbench frame
};

struct RegionReport {
  RegionState state = RegionState::kIdle;
  int points = 0;
  double progress = 0;  ///< dwell 0..1 (for the projected feedback)
  std::optional<Eigen::Vector3d> centroid;
  std::optional<double> fraction;  ///< strips, while touched
  bool covered = false;            ///< a palm, forearm or part lies on it (no touch while so)
  int guard_points = 0;            ///< points in the guard ring
  double tip_outside_m = 0;        ///< how far the fingertip lies outside the box (see max_tip_outside_m)
  /// Buttons: where the fingertip's pad is estimated to rest, workbench frame (z 0); none when
  /// too few readings tell.
  std::optional<Eigen::Vector3d> pad;
};

class TouchDetector {
 public:
  TouchDetector(const PinholeCamera& depth_intrinsics, const Pose& workbench_from_depth, TouchOptions options = {});

  /// Replaces the regions; a region keeps its state if one of the same name stays.
  void SetRegions(std::vector<Region> regions);
  const std::vector<Region>& regions() const { return regions_; }
  /// Feeds a frame of the empty bench; true once background_frames have been seen.
  bool LearnBackground(const DepthFrame& frame);
  bool background_ready() const { return background_count_ >= options_.background_frames; }
  /// Runs the state machines on one frame (its timestamp is the time). Events in region order.
  std::vector<TouchEvent> Process(const DepthFrame& frame);
  /// Every region back to idle, and waiting for release if touched (e.g. after a step change, so
  /// a finger still on a button that appears does not press it).
  void Reset();
  const std::map<std::string, RegionReport>& reports() const { return reports_; }
  /// The depth pixels any region can see: the rest of a frame is never read.
  struct Bounds {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  };
  Bounds CandidateBounds() const;
  const TouchOptions& options() const { return options_; }

 private:
  struct Candidates {
    std::vector<uint32_t> pixels;
    Bounds bounds;
  };
  struct Machine {
    RegionState state = RegionState::kIdle;
    double since_s = 0;  ///< entering/dwelling: dwell start; waiting: when points dropped
    bool below = false;  ///< waiting: points are below release_points
    /// The centroid across the bench, smoothed over the frames (its speed is the one compared
    /// with max_speed_m_s: a handful of points near a box's edge jumps by millimetres per frame).
    Eigen::Vector2d smooth_xy = Eigen::Vector2d::Zero();
    double last_time_s = 0;
    double last_fraction = -1;
    double absent_since_s = -1;  ///< entering/dwelling: when the finger dropped out (-1: it has not)
  };
  /// One region's readings in one frame: what stands inside its box, above the background.
  struct Reading {
    int count = 0;
    Eigen::Vector3d centroid_wb = Eigen::Vector3d::Zero();  ///< their centroid, workbench frame
    double fraction = -1;                                   ///< strips: where along it (0 to 1); -1: none
    int guard_count = 0;                                    ///< points in the guard ring
    bool covered = false;                                   ///< not a fingertip: see TouchOptions::guard_m
    bool reaches_down = false;                              ///< see TouchOptions::max_contact_height_m
    double tip_outside_m = 0;                               ///< see TouchOptions::max_tip_outside_m
    std::optional<Eigen::Vector2d> pad;                     ///< the pad's estimate, region frame
  };
  Candidates FindCandidates(const Region& r) const;
  void BuildNearestBackground();
  Reading Measure(size_t region_index, const DepthFrame& frame) const;
  /// The region's state machine one frame on (time t); the events it fires are appended.
  void Advance(
      const Region& region, const Reading& reading, double t, Machine* m, std::vector<TouchEvent>* events) const;

  PinholeCamera k_;
  Pose workbench_from_depth_;
  TouchOptions options_;
  std::vector<Region> regions_;
  std::vector<Candidates> candidates_;
  std::map<std::string, Machine> machines_;
  std::map<std::string, RegionReport> reports_;
  std::vector<Eigen::Vector3f> rays_;  ///< per pixel: the ray in the sensor frame with z = 1
  // Background: per pixel, Welford mean and M2 of the depth (metres) over valid readings.
  std::vector<double> bg_mean_, bg_m2_;
  std::vector<int> bg_n_;
  int background_count_ = 0;
  std::vector<float> near_, near_sigma_;  ///< nearest background in a 5 x 5 neighbourhood, its spread
};

}  // namespace sar::touch
