// The scanner (docs/scanning.md): each frame segmented and registered, then the pose graph,
// fusion, meshing and colours, each step in its own source (scan_steps.h).
#include "sar/recon/scanner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <unordered_map>

#include "free_space.h"
#include "sar/core/error.h"
#include "sar/core/options.h"
#include "scan_steps.h"

namespace sar::recon {

using scan::ColorView;
using scan::FrameFit;
using scan::KeyCloud;
using scan::KeyframeGraph;
using scan::Readings;
using scan::ScanModelOptions;
using scan::Segment;
using scan::Subsample;

const OptionTable<ScanOptions>& ScanOptions::Table() {
  using O = ScanOptions;
  static const OptionTable<O> table = OptionTable<O>()
                                          .Section("fusion", &O::fusion, FusionOptions::Table())
                                          .Add("plane_distance_m", &O::plane_distance_m, Range::Above(0))
                                          .Add("cluster_tolerance_m", &O::cluster_tolerance_m, Range::Above(0))
                                          .Add("min_cluster_points", &O::min_cluster_points, Range::AtLeast(11))
                                          .Add("background_tolerance_m", &O::background_tolerance_m, Range::Above(0))
                                          .Add("registration_points", &O::registration_points, Range::AtLeast(200))
                                          .Add("min_inlier_fraction", &O::min_inlier_fraction, Range::AboveUpTo(0, 1))
                                          .Add("max_rmse_m", &O::max_rmse_m, Range::Above(0))
                                          .Add("max_step_deg", &O::max_step_deg, Range::Above(0))
                                          .Add("max_step_m", &O::max_step_m, Range::Above(0))
                                          .Add("max_tilt_deg", &O::max_tilt_deg, Range::AboveUpTo(0, 90))
                                          .Add("min_eigen_ratio", &O::min_eigen_ratio, Range::Between(0, 1))
                                          .Add("max_lost_frames", &O::max_lost_frames, Range::AtLeast(1))
                                          .Add("min_frames", &O::min_frames, Range::AtLeast(2))
                                          .Add("keyframe_deg", &O::keyframe_deg, Range::Above(0))
                                          .Add("keyframe_m", &O::keyframe_m, Range::Above(0))
                                          .Add("model_voxel_m", &O::model_voxel_m, Range::Above(0))
                                          .Add("loop_max_deg", &O::loop_max_deg, Range::Above(0))
                                          .Add("turntable_max_off_m", &O::turntable_max_off_m, Range::AtLeast(0))
                                          .Add("min_coverage_deg", &O::min_coverage_deg, Range::Between(0, 360))
                                          .Add("poisson_depth", &O::poisson_depth, Range::Between(5, 12))
                                          .Add("fill_base", &O::fill_base)
                                          .Add("poisson", &O::poisson)
                                          .Section("carve", &O::carve, CarveOptions::Table())
                                          .Add("pass_min_overlap", &O::pass_min_overlap, Range::AboveUpTo(0, 1));
  return table;
}
bool ScanOptions::IsValid(std::string* why) const { return Table().IsValid(*this, why); }
void ScanOptions::Check() const { Table().Check(*this); }

const char* ToString(ScanOutcome outcome) {
  switch (outcome) {
    case ScanOutcome::kComplete:
      return "complete";
    case ScanOutcome::kPartlySeen:
      return "partly seen";
    case ScanOutcome::kTrackingLost:
      return "tracking lost";
    case ScanOutcome::kNoPart:
      return "no part";
    case ScanOutcome::kTooFewFrames:
      return "too few frames";
  }
  return "?";
}

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct Scanner::Impl {
  PinholeCamera k;
  ScanOptions o;
  std::vector<Eigen::Vector3f> rays;  ///< z = 1 rays per pixel (0 where the lens has none)
  std::vector<uint16_t> background;   ///< the empty scene's nearest reading per pixel (0: none)
  std::optional<ColorCamera> color_camera;
  std::vector<ScanFrame> frames;
  std::vector<std::vector<uint16_t>> part_depth;             ///< per frame: the part's readings (0 elsewhere)
  std::vector<Image> colors;                                 ///< per frame (empty when none)
  std::map<size_t, std::vector<uint16_t>> view_depth;        ///< registered frame -> its every reading, for free space
  std::map<size_t, KeyCloud> key_clouds;                     ///< frame -> its registration cloud, for keyframes
  std::vector<Eigen::Vector3f> model_points, model_normals;  ///< object frame
  struct Cell {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero(), normal = Eigen::Vector3f::Zero();
    int n = 0;
  };
  std::unordered_map<int64_t, Cell> cells;  ///< every registered frame's points, averaged per voxel
  std::shared_ptr<const registration::Model> model, model_with_features;
  size_t last_key = 0;
  bool seen_part = false;     ///< a frame has fixed the object frame
  std::string first_failure;  ///< why the frames before that did not see the part
  int lost_run = 0;
  bool lost = false;
  std::string lost_reason;
  double register_s = 0;
  int pass = 0;                       ///< the current pass
  std::vector<size_t> pass_begin{0};  ///< per pass: its first frame
  struct EndedPass {
    bool seen_part = false, lost = false;
    std::string first_failure, lost_reason;
  };
  std::vector<EndedPass> ended;  ///< the passes before the current one

  Readings Read(const DepthFrame& f) const;
  std::optional<Pose> Predict() const;
  void Accumulate(const KeyCloud& cloud, const Pose& object_from_depth);
  void RebuildModel();
  const ScanFrame& Refuse(ScanFrame sf, const std::string& why);
  const ScanFrame& Keep(const ScanFrame& sf, std::vector<uint16_t> depth, const ColorFrame* color, KeyCloud kc);
  /// Stage 1 of Finish: the pose graph over the keyframes refines every registered frame's pose.
  void RefinePoses(size_t begin, size_t end, ScanResult* res);
  /// Of the registered frames in [begin, end): the views' span around the object's vertical axis.
  double Coverage(size_t begin, size_t end) const;
  /// Stage 2 of Finish, for a later pass: its frames registered to the first pass's (false, and
  /// the join says why, when they do not join).
  bool JoinPass(int p, const SurfacePoints& first, ScanResult::PassJoin* join);
  static constexpr float kJoinMargin = 0.003f;
  FreeSpace SpaceSeenBy(size_t begin, size_t end) const;
  static double SeenThrough(const FreeSpace& space, const SurfacePoints& s, const Pose& b_from_a);
  SurfacePoints PassSurface(size_t begin, size_t end) const;
  /// Fuses frame i's part readings at its pose.
  void IntegrateFrame(size_t i, TsdfFusion* fusion) const;
};

Scanner::Scanner(const PinholeCamera& k, ScanOptions o) : impl_(std::make_unique<Impl>()) {
  o.Check();
  impl_->k = k;
  impl_->o = o;
  impl_->rays = k.PixelRays();
}

Scanner::~Scanner() = default;
bool Scanner::lost() const { return impl_->lost; }

void Scanner::NextPass() {
  Impl& m = *impl_;
  m.ended.push_back({m.seen_part, m.lost, m.first_failure, m.lost_reason});
  m.cells.clear();
  m.model_points.clear(), m.model_normals.clear();
  m.model.reset(), m.model_with_features.reset();
  m.last_key = m.frames.size();
  m.seen_part = m.lost = false;
  m.first_failure.clear(), m.lost_reason.clear();
  m.lost_run = 0;
  ++m.pass;
  m.pass_begin.push_back(m.frames.size());
}
RestSuggestion Scanner::SuggestRest() const {
  const Impl& m = *impl_;
  RestSuggestion none;
  if (m.o.poisson) {
    none.reason = "the scan keeps no free space to weigh the rests by (--poisson)";
    return none;
  }
  const size_t begin = m.pass_begin.back(), end = m.frames.size();
  TsdfFusion fusion(m.k, m.o.fusion);
  std::vector<DepthView> carve_views;
  std::vector<Pose> views;
  std::vector<int> view_frames;
  for (size_t i = begin; i < end; ++i) {
    if (!m.frames[i].registered) continue;
    m.IntegrateFrame(i, &fusion);
    const auto it = m.view_depth.find(i);
    if (it != m.view_depth.end()) carve_views.push_back({m.frames[i].object_from_depth, &it->second});
    // Every fourth view (12 degrees apart on a turn of 120 frames) is enough to weigh a rest by.
    if (views.empty() || (i - begin) % 4 == 0) {
      views.push_back(m.frames[i].object_from_depth);
      view_frames.push_back(static_cast<int>(i - begin) + 1);
    }
  }
  if (static_cast<int>(carve_views.size()) < m.o.min_frames) {
    none.reason = "the pass registered " + std::to_string(carve_views.size()) + " frames, at least " +
                  std::to_string(m.o.min_frames) + " are needed";
    return none;
  }
  const CarvedMesh carved = fusion.ExtractCarvedMesh(carve_views, m.o.carve);
  return scan::ChooseRest(carved.mesh, carved.seen, views, view_frames, m.k, m.o.plane_distance_m);
}

const std::vector<ScanFrame>& Scanner::frames() const { return impl_->frames; }
void Scanner::SetColorCamera(const ColorCamera& c) { impl_->color_camera = c; }

void Scanner::AddBackground(const DepthFrame& f) {
  Impl& m = *impl_;
  SAR_CHECK_MSG(m.frames.empty(), "the empty scene is scanned before the part");
  if (f.depth_mm.size() != m.rays.size())
    throw InputError({"", 0, 0, "empty-scene frame"}, "an empty-scene frame of another size than the sensor's");
  if (m.background.empty()) m.background.assign(m.rays.size(), 0);
  for (size_t i = 0; i < m.rays.size(); ++i) {
    const uint16_t d = f.depth_mm[i];
    if (d != 0 && (m.background[i] == 0 || d < m.background[i])) m.background[i] = d;
  }
}

Readings Scanner::Impl::Read(const DepthFrame& f) const {
  Readings r;
  const float max_mm = static_cast<float>(o.fusion.max_depth_m * 1000);
  const float tol_mm = static_cast<float>(o.background_tolerance_m * 1000);
  for (int y = 0; y < f.height; y += 2) {
    for (int x = 0; x < f.width; x += 2) {
      const size_t i = static_cast<size_t>(y) * f.width + x;
      const uint16_t mm = f.depth_mm[i];
      if (mm == 0 || mm > max_mm || rays[i].z() == 0) continue;
      r.points.push_back(rays[i] * (mm * 0.001f));
      r.pixel.push_back(static_cast<int>(i));
      r.background.push_back(!background.empty() && background[i] != 0 && mm > background[i] - tol_mm);
    }
  }
  return r;
}

// The prediction: the last pose moved on by the mean of the last few steps between consecutive
// registered frames (a turntable turns evenly, a hand moves smoothly; the mean holds the motion
// through views that constrain it weakly, where ICP keeps the prediction). None before the part
// has been seen.
std::optional<Pose> Scanner::Impl::Predict() const {
  constexpr int kSteps = 5;
  std::vector<const ScanFrame*> run;  // newest first, consecutive registered frames
  for (auto it = frames.rbegin(); it != frames.rend() && static_cast<int>(run.size()) <= kSteps; ++it) {
    if (it->pass != pass) break;
    if (!it->registered) {
      if (run.empty()) continue;
      break;
    }
    if (!run.empty() && run.back()->index != it->index + 1) break;
    run.push_back(&*it);
  }
  if (run.empty()) return std::nullopt;
  if (run.size() < 2 || lost_run != 0) return run.front()->object_from_depth;
  Eigen::Vector3d w = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
  for (size_t i = 0; i + 1 < run.size(); ++i) {
    const Pose step = run[i + 1]->object_from_depth.Inverse() * run[i]->object_from_depth;
    const Eigen::AngleAxisd aa(step.rotation());
    w += aa.angle() * aa.axis(), t += step.translation();
  }
  const double n = static_cast<double>(run.size() - 1);
  w /= n, t /= n;
  const Eigen::Quaterniond r(w.norm() > 1e-12 ? Eigen::AngleAxisd(w.norm(), w.normalized())
                                              : Eigen::AngleAxisd::Identity());
  return run.front()->object_from_depth * Pose(r, t);
}

void Scanner::Impl::Accumulate(const KeyCloud& c, const Pose& object_from_depth) {
  const float inv = static_cast<float>(1.0 / o.model_voxel_m);
  for (size_t i = 0; i < c.points.size(); ++i) {
    const Eigen::Vector3f p = scan::Transform(object_from_depth, c.points[i]);
    const Eigen::Vector3f g = p * inv;
    const int64_t key = ((static_cast<int64_t>(std::floor(g.x())) + (1 << 20)) << 42) |
                        ((static_cast<int64_t>(std::floor(g.y())) + (1 << 20)) << 21) |
                        (static_cast<int64_t>(std::floor(g.z())) + (1 << 20));
    Cell& cell = cells[key];
    cell.sum += p;
    cell.normal += scan::Rotate(object_from_depth, c.normals[i]);
    ++cell.n;
  }
}

void Scanner::Impl::RebuildModel() {
  // The mean of each voxel's readings: the model is less noisy than any one frame.
  model_points.clear(), model_normals.clear();
  for (const auto& [key, cell] : cells) {
    if (cell.normal.norm() < 1e-6f) continue;
    model_points.push_back(cell.sum / static_cast<float>(cell.n));
    model_normals.push_back(cell.normal.normalized());
  }
  model = registration::Model::FromPoints(model_points, model_normals, ScanModelOptions(o), false);
  model_with_features.reset();
}

// A frame that did not register. Before the part has been seen it waits for the part; after,
// `max_lost_frames` in a row lose tracking and stop the scan.
const ScanFrame& Scanner::Impl::Refuse(ScanFrame sf, const std::string& why) {
  if (!seen_part) {
    sf.reason = "no part in view: " + why;
    if (first_failure.empty()) first_failure = "frame " + std::to_string(sf.index) + ": " + why;
  } else {
    sf.reason = why;
    if (++lost_run >= o.max_lost_frames) {
      lost = true;
      lost_reason = "tracking lost at frame " + std::to_string(sf.index) + " (" + std::to_string(lost_run) +
                    " frames in a row did not register; the last: " + why + ")";
    }
  }
  frames.push_back(sf);
  part_depth.emplace_back();
  colors.emplace_back();
  return frames.back();
}

const ScanFrame& Scanner::Impl::Keep(const ScanFrame& sf,
                                     std::vector<uint16_t> depth,
                                     const ColorFrame* color,
                                     KeyCloud kc) {
  lost_run = 0;
  seen_part = true;
  frames.push_back(sf);
  part_depth.push_back(std::move(depth));
  colors.push_back(color ? color->image : Image());
  Accumulate(kc, sf.object_from_depth);
  if (sf.keyframe) {
    last_key = frames.size() - 1;
    RebuildModel();
    key_clouds[frames.size() - 1] = std::move(kc);
  }
  return frames.back();
}

const ScanFrame& Scanner::Add(const DepthFrame& f, const ColorFrame* color) {
  Impl& m = *impl_;
  const auto t0 = std::chrono::steady_clock::now();
  if (f.width != m.k.width || f.height != m.k.height || f.depth_mm.size() != m.rays.size()) {
    throw InputError({"", 0, 0, "depth frame"},
                     "depth frame " + std::to_string(f.index) + " is " + std::to_string(f.width) + "x" +
                         std::to_string(f.height) + ", the sensor's are " + std::to_string(m.k.width) + "x" +
                         std::to_string(m.k.height));
  }
  SAR_CHECK_MSG(!m.lost, "tracking was lost: the scan has stopped");
  struct Timed {  // the frame's time counts towards register_s however it ends
    double* total;
    std::chrono::steady_clock::time_point t0;
    ~Timed() { *total += Seconds(t0); }
  } timed{&m.register_s, t0};
  ScanFrame sf;
  sf.index = f.index;
  sf.pass = m.pass;
  const std::optional<Pose> predicted = m.Predict();

  // 1-3. The part: the bench plane, the readings above it in the scan region, their clusters (the
  //      largest and those near it).
  const Segment seg = scan::SegmentPart(f, m.Read(f), m.rays, m.o, predicted);
  if (!seg.failure.empty()) return m.Refuse(sf, seg.failure);
  sf.part_points = seg.part_points;

  // 4. The registration cloud: the view in the depth sensor's frame, downsampled, with normals
  //    towards the sensor.
  registration::Cloud view_in_depth;
  view_in_depth.viewpoint = Eigen::Vector3f::Zero();
  for (int i : Subsample(seg.points, m.o.registration_points)) view_in_depth.points.push_back(seg.points[i]);
  view_in_depth.valid_in_region = static_cast<int>(view_in_depth.points.size());
  registration::EstimateNormals(&view_in_depth, 0.008, Eigen::Vector3f::Zero());
  KeyCloud kc{view_in_depth.points, view_in_depth.normals};

  if (!predicted) {
    // The first view of the part fixes the object frame.
    sf.object_from_depth = scan::ObjectFrameOfFirstView(seg.points, seg.bench).Inverse();
    sf.registered = true;
    sf.keyframe = true;
    sf.method = "first";
    sf.inlier_fraction = 1;
  } else {
    // 5. Registered to the model so far.
    auto with_features = [&m]() -> const registration::Model& {
      if (!m.model_with_features) {
        m.model_with_features =
            registration::Model::FromPoints(m.model_points, m.model_normals, ScanModelOptions(m.o), true);
      }
      return *m.model_with_features;
    };
    const FrameFit fit =
        scan::RegisterFrame(view_in_depth, *m.model, with_features, *predicted, seg.bench, seg.points, m.o);
    sf.method = fit.method;
    sf.inlier_fraction = fit.inlier_fraction;
    sf.rmse_m = fit.rmse_m;
    if (!fit.success) return m.Refuse(sf, "did not register: " + fit.reason);
    sf.registered = true;
    sf.object_from_depth = fit.object_from_depth;
    const Pose from_key = m.frames[m.last_key].object_from_depth.Inverse() * sf.object_from_depth;
    sf.keyframe =
        from_key.AngleRad() * 180 / M_PI >= m.o.keyframe_deg || from_key.translation().norm() >= m.o.keyframe_m;
  }
  const ScanFrame& kept = m.Keep(sf, seg.depth_mm, color, std::move(kc));
  if (!m.o.poisson) m.view_depth[m.frames.size() - 1] = f.depth_mm;
  return kept;
}

void Scanner::Impl::RefinePoses(size_t begin, size_t end, ScanResult* res) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<size_t> keys;
  for (size_t i = begin; i < end; ++i) {
    if (frames[i].keyframe) keys.push_back(i);
  }
  if (keys.empty()) return;
  res->keyframes += static_cast<int>(keys.size());
  std::vector<Pose> nodes;
  std::vector<const KeyCloud*> clouds;
  for (size_t key : keys) nodes.push_back(frames[key].object_from_depth), clouds.push_back(&key_clouds.at(key));
  const KeyframeGraph graph = scan::BuildKeyframeGraph(nodes, clouds, o);
  res->loop_edges += static_cast<int>(graph.loop_edges.size());
  // A turntable's views turn about one axis; the frames were registered keeping the part on the
  // bench, so their chained poses show it (a hand-held sensor's rise and tilt).
  const scan::Turntable turntable =
      o.turntable_max_off_m > 0 ? scan::FitTurntable(nodes, o.turntable_max_off_m, 1.0) : scan::Turntable();
  res->turntable_passes += turntable.found;
  const std::vector<Pose> refined = turntable.found ? scan::OptimizeTurntableGraph(nodes, graph.edges, turntable)
                                                    : OptimizePoseGraph(nodes, graph.edges);
  if (begin == 0) {  // the first pass's figures
    res->loop_residual_before_m = scan::LoopResidual(graph, nodes, clouds);
    res->loop_residual_after_m = scan::LoopResidual(graph, refined, clouds);
  }
  // Every frame moves with the keyframe before it.
  size_t key = 0;
  Pose correction;
  for (size_t i = begin; i < end; ++i) {
    if (key < keys.size() && keys[key] == i) {
      correction = refined[key] * nodes[key].Inverse();
      ++key;
    }
    if (frames[i].registered) frames[i].object_from_depth = correction * frames[i].object_from_depth;
  }
  res->graph_s += Seconds(t0);
}

double Scanner::Impl::Coverage(size_t begin, size_t end) const {
  std::vector<double> az;
  for (size_t i = begin; i < end; ++i) {
    if (!frames[i].registered) continue;
    const Eigen::Vector3d c = frames[i].object_from_depth.translation();
    az.push_back(std::atan2(c.y(), c.x()) * 180 / M_PI);
  }
  if (az.empty()) return 0;
  std::sort(az.begin(), az.end());
  double gap = 360 - (az.back() - az.front());
  for (size_t i = 1; i < az.size(); ++i) gap = std::max(gap, az[i] - az[i - 1]);
  return 360 - gap;
}

void Scanner::Impl::IntegrateFrame(size_t i, TsdfFusion* fusion) const {
  DepthFrame f;
  f.index = frames[i].index;
  f.width = k.width, f.height = k.height;
  f.intrinsics = k;
  f.depth_mm = part_depth[i];
  fusion->Integrate(f, frames[i].object_from_depth);
}

// The fused surface of one pass's registered frames, in its object frame.
SurfacePoints Scanner::Impl::PassSurface(size_t begin, size_t end) const {
  TsdfFusion fusion(k, o.fusion);
  for (size_t i = begin; i < end; ++i) {
    if (!frames[i].registered) continue;
    IntegrateFrame(i, &fusion);
  }
  return fusion.SurfaceOf(fusion.ExtractMesh());
}

// The free space the views of frames [begin, end) saw (every third; their poses in frame B).
FreeSpace Scanner::Impl::SpaceSeenBy(size_t begin, size_t end) const {
  std::vector<DepthView> views;
  for (size_t i = begin; i < end; i += 3) {
    const auto it = view_depth.find(i);
    if (frames[i].registered && it != view_depth.end()) views.push_back({frames[i].object_from_depth, &it->second});
  }
  return FreeSpace(k, views, kJoinMargin, 1);
}

// Of the surface `s` (every second point; in frame A), the share at odds with what was seen in
// frame B: where a view of `space` read past it (looking at it within 70 degrees of its normal),
// or under B's bench.
double Scanner::Impl::SeenThrough(const FreeSpace& space, const SurfacePoints& s, const Pose& b_from_a) {
  if (s.points.empty() || space.views() == 0) return 0;
  size_t through = 0, n = 0;
  for (size_t j = 0; j < s.points.size(); j += 2, ++n) {
    const Eigen::Vector3f p = scan::Transform(b_from_a, s.points[j]), normal = scan::Rotate(b_from_a, s.normals[j]);
    through += p.z() < -kJoinMargin || space.Votes(p, &normal, 0.34f) > 0;
  }
  return static_cast<double>(through) / static_cast<double>(n);
}

bool Scanner::Impl::JoinPass(int p, const SurfacePoints& first, ScanResult::PassJoin* join) {
  const size_t begin = pass_begin[p],
               end = p + 1 < static_cast<int>(pass_begin.size()) ? pass_begin[p + 1] : frames.size();
  const SurfacePoints mine = PassSurface(begin, end);
  const std::vector<scan::PassFit> fits = scan::RegisterPass(first, mine, o);
  const FreeSpace first_space = SpaceSeenBy(0, pass_begin[1]), my_space = SpaceSeenBy(begin, end);
  auto conflict_of = [&](const Pose& first_from_pass) {
    return 0.5 *
           (SeenThrough(my_space, first, first_from_pass.Inverse()) + SeenThrough(first_space, mine, first_from_pass));
  };
  // Of the fits that hold, the one least at odds with the free space each pass saw.
  const scan::PassFit* best = nullptr;
  for (const scan::PassFit& fit : fits) {
    if (!fit.success) continue;
    ++join->fits;
    const double conflict = conflict_of(fit.first_from_pass);
    // Fits are in order of overlap: a later one must be clearly less at odds to be taken.
    if (!best || conflict < join->seen_through - 0.005) best = &fit, join->seen_through = conflict;
  }
  join->joined = best != nullptr;
  join->reason = best ? "" : fits.front().reason;
  if (best) join->overlap = best->overlap, join->rmse_m = best->rmse_m, join->first_from_pass = best->first_from_pass;
  for (size_t i = begin; i < end; ++i) {
    if (!frames[i].registered) continue;
    if (best) {
      frames[i].object_from_depth = best->first_from_pass * frames[i].object_from_depth;
    } else {
      frames[i].registered = false;
      frames[i].reason = "pass " + std::to_string(p + 1) + " did not join the first: " + join->reason;
    }
  }
  return best != nullptr;
}

ScanResult Scanner::Finish() {
  Impl& m = *impl_;
  ScanResult res;
  res.register_s = m.register_s;
  // Each pass: its end, and whether it saw the part, lost tracking, registered enough.
  std::vector<Impl::EndedPass> states = m.ended;
  states.push_back({m.seen_part, m.lost, m.first_failure, m.lost_reason});
  const int passes = static_cast<int>(states.size());
  auto end_of = [&](int p) { return p + 1 < passes ? m.pass_begin[p + 1] : m.frames.size(); };
  auto registered_in = [&](int p) {
    int n = 0;
    for (size_t i = m.pass_begin[p]; i < end_of(p); ++i) n += m.frames[i].registered;
    return n;
  };
  if (!states[0].seen_part) {
    res.frames = m.frames;
    res.outcome = ScanOutcome::kNoPart;
    res.reason = "no part in view in any of the " + std::to_string(end_of(0)) + " frames" +
                 (states[0].first_failure.empty() ? "" : " (" + states[0].first_failure + ")");
    return res;
  }
  if (registered_in(0) < m.o.min_frames) {
    res.frames = m.frames;
    res.outcome = ScanOutcome::kTooFewFrames;
    res.reason = "too few frames: " + std::to_string(registered_in(0)) + " of " + std::to_string(end_of(0)) +
                 " registered, at least " + std::to_string(m.o.min_frames) + " are needed to make a model" +
                 (states[0].lost ? " (" + states[0].lost_reason + ")" : "");
    return res;
  }

  // 1. The pose graph over each pass's keyframes; each pass's views round the part.
  std::string incomplete;  // why not complete, when a pass says so
  double coverage = 360;
  for (int p = 0; p < passes; ++p) {
    m.RefinePoses(m.pass_begin[p], end_of(p), &res);
    coverage = std::min(coverage, m.Coverage(m.pass_begin[p], end_of(p)));
    if (states[p].lost && incomplete.empty())
      incomplete = (passes > 1 ? "pass " + std::to_string(p + 1) + ": " : "") + states[p].lost_reason;
  }
  for (const ScanFrame& f : m.frames) res.fallbacks += f.registered && f.method == "fpfh";
  res.coverage_deg = coverage;

  // 2. Later passes joined to the first: a pass that does not join, or saw too little, is left out.
  FusionOptions fusion_options = m.o.fusion;
  CarveOptions carve = m.o.carve;
  if (passes > 1) {
    const SurfacePoints first = m.PassSurface(0, end_of(0));
    for (int p = 1; p < passes; ++p) {
      ScanResult::PassJoin join;
      if (registered_in(p) < m.o.min_frames) {
        join.reason = "pass " + std::to_string(p + 1) + ": " + std::to_string(registered_in(p)) +
                      " frames registered, at least " + std::to_string(m.o.min_frames) + " are needed" +
                      (!states[p].seen_part ? " (no part in view: " + states[p].first_failure + ")" : "");
        for (size_t i = m.pass_begin[p]; i < end_of(p); ++i) m.frames[i].registered = false;
      } else if (!m.JoinPass(p, first, &join)) {
        join.reason = "pass " + std::to_string(p + 1) + " did not join the first: " + join.reason;
      }
      if (!join.joined && incomplete.empty()) incomplete = join.reason;
      res.passes += join.joined;
      res.joins.push_back(join);
    }
    if (res.passes > 1) {
      // The underside was seen: the field reaches below the first pass's support, and nothing is
      // closed on it.
      fusion_options.region.min().z() = -0.01;
      carve.support_z_m = -0.012;
      carve.benches.emplace_back(0, 0, 1, 0);
      for (const ScanResult::PassJoin& j : res.joins) {
        if (!j.joined) continue;
        const Eigen::Vector3d n = j.first_from_pass.rotation() * Eigen::Vector3d::UnitZ();
        carve.benches.emplace_back(n.x(), n.y(), n.z(), -n.dot(j.first_from_pass.translation()));
      }
    }
  }

  // 3. Fusion of the part's readings, and the surface.
  TsdfFusion fusion(m.k, fusion_options);
  for (size_t i = 0; i < m.frames.size(); ++i) {
    if (!m.frames[i].registered) continue;
    m.IntegrateFrame(i, &fusion);
  }
  res.integrate_s = fusion.integrate_seconds();
  auto t0 = std::chrono::steady_clock::now();
  res.tsdf_mesh.source = "scan (TSDF)";
  res.tsdf_mesh.primitives.push_back(fusion.ExtractMesh());
  res.surface_s = Seconds(t0);
  res.surface = fusion.SurfaceOf(res.tsdf_mesh.primitives[0]);

  // 4. The mesh.
  t0 = std::chrono::steady_clock::now();
  MeshPrimitive prim;
  if (m.o.poisson) {
    const bool base = m.o.fill_base && res.passes == 1;
    prim = PoissonMesh(res.surface, m.o.poisson_depth, base ? std::optional<float>(0.0f) : std::nullopt);
  } else {
    std::vector<DepthView> views;
    for (const auto& [i, depth] : m.view_depth) {
      if (m.frames[i].registered) views.push_back({m.frames[i].object_from_depth, &depth});
    }
    CarvedMesh carved = fusion.ExtractCarvedMesh(views, carve);
    prim = std::move(carved.mesh);
    res.seen = std::move(carved.seen);
    res.empty_voxels = carved.empty_voxels, res.unseen_voxels = carved.unseen_voxels;
  }
  res.watertight = !prim.indices.empty() && OpenEdges(prim) == 0;
  res.mesh_s = Seconds(t0);

  // 5. Vertex colours.
  t0 = std::chrono::steady_clock::now();
  if (m.color_camera) {
    std::vector<ColorView> views;
    for (size_t i = 0; i < m.frames.size(); ++i) {
      if (m.frames[i].registered && !m.colors[i].empty())
        views.push_back({m.frames[i].object_from_depth, &m.part_depth[i], &m.colors[i]});
    }
    scan::ColorVertices(&prim, views, m.k, *m.color_camera);
  }
  res.color_s = Seconds(t0);
  res.mesh.source = "scan";
  res.mesh.primitives.push_back(std::move(prim));

  // 6. The stated frame: everything moves into it.
  const StatedFrame stated = FindStatedFrame(res.mesh.primitives[0]);
  res.frame_ambiguous = stated.ambiguous;
  const Pose to_stated = stated.mesh_from_stated.Inverse();
  auto move = [&to_stated](std::vector<Eigen::Vector3f>* points, std::vector<Eigen::Vector3f>* normals) {
    for (Eigen::Vector3f& p : *points) p = scan::Transform(to_stated, p);
    for (Eigen::Vector3f& n : *normals) n = scan::Rotate(to_stated, n);
  };
  for (Mesh* mesh : {&res.mesh, &res.tsdf_mesh}) {
    for (MeshPrimitive& p : mesh->primitives) move(&p.positions, &p.normals);
  }
  move(&res.surface.points, &res.surface.normals);
  for (ScanFrame& f : m.frames) {
    if (f.registered) f.object_from_depth = to_stated * f.object_from_depth;
  }

  // 7. Complete? Not when a pass lost tracking (the scan stopped there) or did not join.
  if (!incomplete.empty()) {
    res.reason = incomplete;
    const bool lost = std::any_of(states.begin(), states.end(), [](const Impl::EndedPass& e) { return e.lost; });
    res.outcome = lost ? ScanOutcome::kTrackingLost : ScanOutcome::kPartlySeen;
  } else if (res.coverage_deg < m.o.min_coverage_deg) {
    char buf[200];
    std::snprintf(buf,
                  sizeof buf,
                  "the views cover %.0f degrees around the part (at least %.0f wanted): a side is unseen",
                  res.coverage_deg,
                  m.o.min_coverage_deg);
    res.reason = buf;
    res.outcome = ScanOutcome::kPartlySeen;
  } else {
    res.outcome = ScanOutcome::kComplete;
  }
  res.frames = m.frames;
  res.complete = res.outcome == ScanOutcome::kComplete;
  return res;
}

}  // namespace sar::recon
