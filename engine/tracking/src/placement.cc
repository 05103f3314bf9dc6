#include "sar/tracking/placement.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <sstream>

#include "geometry.h"
#include "sar/core/error.h"
#include "sar/registration/cloud.h"

namespace sar::tracking {

using registration::AlignReport;
using registration::Cloud;

PlacementOptions::PlacementOptions() {
  // From where the part goes: an offset of a centimetre or a few degrees is still within reach,
  // so the error can be told; a part turned further is found by the search.
  icp.max_distance_m = 0.015;
  icp.max_iterations = 60;
  icp.symmetric_weight = 0.5;
  icp.symmetric_points = 500;
  search.inlier_distance_m = 0.004;
  search.min_inlier_fraction = 0.6;
  search.max_rmse_m = 0.003;
  search.max_iterations = 5000;
  search.occluder_gap_m = 0.01;
  search.score_margin_m = 0.01;
  search_refine.max_distance_m = 0.01;
  search_refine.max_iterations = 30;
}

const char* ToString(PlacementReading::Verdict v) {
  switch (v) {
    case PlacementReading::Verdict::kPlaced:
      return "placed";
    case PlacementReading::Verdict::kWrongPose:
      return "wrong_pose";
    case PlacementReading::Verdict::kWrongPart:
      return "wrong_part";
    case PlacementReading::Verdict::kMissing:
      return "missing";
    case PlacementReading::Verdict::kObstructed:
      return "obstructed";
    case PlacementReading::Verdict::kUnknown:
      return "unknown";
  }
  return "?";
}

PlacementCheck::PlacementCheck(const PinholeCamera& k, const Pose& workbench_from_depth, PlacementOptions options)
    : k_(k), workbench_from_depth_(workbench_from_depth), o_(options) {
  rays_ = DepthRays(k);
}

namespace {

bool Accepted(const AlignReport& r, double min_coverage) { return r.success && r.coverage >= min_coverage; }

// The model turned by `deg` about its vertical through the middle of its box, against itself:
// the mean distance of its points to the model's surface, and the share of them farther than
// `far_m` (a feature that moves: a breather on a cover).
struct Turned {
  double mean_m = 1.0;
  double far = 1.0;
};
Turned TurnedDistance(const registration::Model& model, double deg, double far_m) {
  const Eigen::Vector3f c = model.bounds().center();
  const Eigen::Matrix3f r = Eigen::AngleAxisf(static_cast<float>(deg * M_PI / 180), Eigen::Vector3f::UnitZ()).matrix();
  const std::vector<Eigen::Vector3f>& pts = model.points();
  double sum = 0;
  int n = 0, far = 0;
  for (size_t i = 0; i < pts.size(); i += 3) {
    const Eigen::Vector3f q = r * (pts[i] - c) + c;
    const int j = model.Nearest(q);
    // Point to plane: the samples lie a spacing apart, the surface through them does not.
    const double d =
        j < 0 ? 0.01 : std::abs(model.normals()[static_cast<size_t>(j)].dot(q - pts[static_cast<size_t>(j)]));
    sum += d;
    far += d > far_m;
    ++n;
  }
  Turned t;
  if (n) t.mean_m = sum / n, t.far = static_cast<double>(far) / n;
  return t;
}

}  // namespace

TurnSymmetry FindTurnSymmetry(const registration::Model& model, double tolerance_m) {
  constexpr double kFeatureM = 0.004, kMaxMoved = 0.01;
  TurnSymmetry s;
  std::map<long, Turned> seen;  // by the turn in hundredths of a degree
  auto turned = [&](double deg) -> const Turned& {
    const long key = std::lround(deg * 100);
    auto it = seen.find(key);
    if (it == seen.end()) it = seen.emplace(key, TurnedDistance(model, deg, kFeatureM)).first;
    return it->second;
  };
  auto same = [&](double deg) {
    const Turned& t = turned(deg);
    return t.mean_m < tolerance_m && t.far < kMaxMoved;
  };
  if (same(7) && same(13) && same(29)) {
    s.order = 0;
    return s;
  }
  for (int n = 36; n >= 2 && s.order == 1; --n) {
    if (same(360.0 / n)) s.order = n;
  }
  // Lookalikes: turns that are not the same, by multiples of 360/n, n up to 12.
  const double period = 360.0 / s.order;
  std::vector<double> lookalikes;
  for (int n = 2; n <= 12; ++n) {
    for (int k = 1; k < n; ++k) {
      const double deg = 360.0 * k / n;
      if (deg >= period - 1e-6) continue;  // the same as a smaller turn, by the symmetry
      const Turned& t = turned(deg);
      if (t.mean_m >= tolerance_m || t.far < kMaxMoved) continue;
      if (std::none_of(lookalikes.begin(), lookalikes.end(), [&](double d) { return std::abs(d - deg) < 0.5; }))
        lookalikes.push_back(deg);
    }
  }
  std::sort(lookalikes.begin(), lookalikes.end());
  s.lookalike_deg = lookalikes;
  return s;
}

PlacementReading PlacementCheck::Check(const std::vector<const DepthFrame*>& frames,
                                       const std::vector<PlacementCandidate>& candidates,
                                       const Pose& target,
                                       double within_m,
                                       double within_rad,
                                       const std::vector<KnownSurface>& assembly,
                                       bool search,
                                       const PlacementReading* last) const {
  SAR_CHECK_MSG(!candidates.empty() && candidates[0].model, "no part to check");
  SAR_CHECK_MSG(!frames.empty(), "no frames");
  const auto start = std::chrono::steady_clock::now();
  using Verdict = PlacementReading::Verdict;
  PlacementReading r;
  r.frames = static_cast<int>(frames.size());
  const registration::Model& expected = *candidates[0].model;
  const Eigen::Vector3d centre = expected.bounds().center().cast<double>();  // model frame

  // The place: the part's box where it goes, grown sideways, from a little above its bottom (what
  // it stands on is below) to well above its top (a hand).
  const Eigen::AlignedBox3d box = PosedBounds(expected, target);
  const Eigen::Vector3d grow(o_.margin_m, o_.margin_m, 0);
  const Eigen::AlignedBox3d region(box.min() - grow + Eigen::Vector3d(0, 0, o_.floor_m),
                                   box.max() + grow + Eigen::Vector3d(0, 0, o_.above_m));
  // The pixels that can see it: the region's corners in the depth image.
  const Pose depth_from_workbench = workbench_from_depth_.Inverse();
  double u0 = k_.width, v0 = k_.height, u1 = 0, v1 = 0;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c = depth_from_workbench * region.corner(static_cast<Eigen::AlignedBox3d::CornerType>(i));
    if (c.z() <= 0) continue;
    const Eigen::Vector2d px = k_.Project(c);
    u0 = std::min(u0, px.x()), v0 = std::min(v0, px.y()), u1 = std::max(u1, px.x()), v1 = std::max(v1, px.y());
  }
  const int x0 = std::clamp(static_cast<int>(std::floor(u0)) - 2, 0, k_.width);
  const int x1 = std::clamp(static_cast<int>(std::ceil(u1)) + 2, 0, k_.width);
  const int y0 = std::clamp(static_cast<int>(std::floor(v0)) - 2, 0, k_.height);
  const int y1 = std::clamp(static_cast<int>(std::ceil(v1)) + 2, 0, k_.height);
  // A hand is over the part when it is above the part's footprint where it goes (grown a little):
  // it may still be holding it there. A hand elsewhere in the place (leaving it after letting
  // go, towards the operator) is not, and its readings are left out.
  auto over_part = [&](const Eigen::Vector3f& p) {
    return p.x() >= box.min().x() - o_.hand_margin_m && p.x() <= box.max().x() + o_.hand_margin_m &&
           p.y() >= box.min().y() - o_.hand_margin_m && p.y() <= box.max().y() + o_.hand_margin_m;
  };

  // The new readings: in the place, not the assembly's.
  Cloud cloud;
  cloud.timestamp_s = frames.back()->timestamp_s;
  cloud.viewpoint = workbench_from_depth_.translation().cast<float>();
  std::vector<Pose> model_from_workbench;
  for (const KnownSurface& s : assembly) model_from_workbench.push_back(s.workbench_from_model.Inverse());
  const Eigen::Matrix3f rot = workbench_from_depth_.RotationMatrix().cast<float>();
  const Eigen::Vector3f trans = workbench_from_depth_.translation().cast<float>();
  const float explained2 = static_cast<float>(o_.explained_m * o_.explained_m);
  // Per frame: where its readings start in the cloud, and how many are of a hand above the place.
  std::vector<size_t> frame_start;
  std::vector<int> frame_hand;
  const float hand_z = static_cast<float>(box.max().z() + o_.hand_above_m);
  for (const DepthFrame* frame : frames) {
    SAR_CHECK_MSG(frame->width == k_.width && frame->height == k_.height, "a depth frame of another size");
    frame_start.push_back(cloud.points.size());
    frame_hand.push_back(0);
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        const size_t i = static_cast<size_t>(y) * k_.width + x;
        const uint16_t mm = frame->depth_mm[i];
        if (mm == 0 || std::isnan(rays_[i].x())) continue;
        const Eigen::Vector3f p = rot * (rays_[i] * (mm * 0.001f)) + trans;
        if (!region.contains(p.cast<double>())) continue;
        if (p.z() > hand_z && !over_part(p)) continue;
        bool known = false;
        for (size_t s = 0; s < assembly.size() && !known; ++s) {
          const Eigen::Vector3f q = (model_from_workbench[s] * p.cast<double>()).cast<float>();
          const int n = assembly[s].model->Nearest(q);
          known = n >= 0 && (assembly[s].model->points()[static_cast<size_t>(n)] - q).squaredNorm() < explained2;
        }
        if (!known) {
          cloud.points.push_back(p);
          frame_hand.back() += p.z() > hand_z;
        }
      }
    }
  }
  // The frames a hand was over the place in are left out while enough are clear of it: the hand
  // that has just let go of the part does not hold the check up for the whole pool.
  std::vector<size_t> clear;
  for (size_t f = 0; f < frames.size(); ++f)
    if (frame_hand[f] < o_.min_hand_points) clear.push_back(f);
  r.first_frame_s = frames.front()->timestamp_s;
  // The frames left out, kept to tell afterwards since when the part has been there.
  std::vector<Eigen::Vector3f> all_points;
  std::vector<size_t> all_start;
  std::vector<bool> is_clear(frames.size(), false);
  for (size_t f : clear) is_clear[f] = true;
  if (clear.size() < frames.size() && static_cast<int>(clear.size()) >= o_.min_clear_frames) {
    all_points = cloud.points;
    all_start = frame_start;
    std::vector<Eigen::Vector3f> kept;
    for (size_t f : clear) {
      const size_t end = f + 1 < frames.size() ? frame_start[f + 1] : cloud.points.size();
      kept.insert(kept.end(),
                  cloud.points.begin() + static_cast<long>(frame_start[f]),
                  cloud.points.begin() + static_cast<long>(end));
    }
    cloud.points = std::move(kept);
    r.frames = static_cast<int>(clear.size());
    r.first_frame_s = frames[clear.front()]->timestamp_s;
  }
  cloud.valid_in_region = static_cast<int>(cloud.points.size());
  r.new_points = cloud.valid_in_region;
  // A hand: readings well above the top of the part (the one found, else the expected one where it goes).
  auto count_hand = [&](double top_z) {
    r.hand_points = 0;
    for (const Eigen::Vector3f& p : cloud.points) r.hand_points += p.z() > top_z + o_.hand_above_m;
    return r.hand_points >= o_.min_hand_points * r.frames;
  };
  auto finish = [&](Verdict v, const std::string& why) {
    r.verdict = v;
    r.reason = why;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return r;
  };
  bool hand = count_hand(box.max().z());
  if (r.new_points - r.hand_points < o_.min_points * r.frames) {
    std::ostringstream os;
    os << r.new_points - r.hand_points << " new readings in " << r.frames << " frames where the " << candidates[0].name
       << " goes";
    if (hand)
      return finish(Verdict::kObstructed, os.str() + ", " + std::to_string(r.hand_points) + " of a hand above it");
    return finish(Verdict::kMissing, os.str() + " (" + std::to_string(o_.min_points * r.frames) + " needed)");
  }

  auto take = [&](const AlignReport& fit, const PlacementCandidate& c) {
    r.part = c.name;
    r.workbench_from_part = fit.target_from_model;
    // At the part's centre: a mesh drawn in the assembly's frame has its origin elsewhere, and a
    // turn would read as an offset there.
    const Pose target_from_found = target.Inverse() * fit.target_from_model;
    r.offset_m = target_from_found * centre - centre;
    // The turn about the vertical and the tilt of it; a turn the part's symmetry cannot show is
    // taken out (to the nearest equivalent one).
    const Eigen::Matrix3d rel = target_from_found.RotationMatrix();
    const Eigen::Vector3d up = rel * Eigen::Vector3d::UnitZ();
    const double tilt = std::acos(std::clamp(up.z(), -1.0, 1.0));
    const Eigen::Matrix3d turn =
        Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()).toRotationMatrix() * rel;
    double spin = std::atan2(turn(1, 0), turn(0, 0));  // about z only, once untilted
    if (c.symmetry.continuous()) {
      spin = 0;
    } else if (c.symmetry.order > 1) {
      const double step = 2 * M_PI / c.symmetry.order;
      spin -= step * std::round(spin / step);
    }
    r.tilt_deg = tilt * 180 / M_PI;
    r.angle_deg = std::hypot(tilt, spin) * 180 / M_PI;
    r.inlier_fraction = fit.inlier_fraction;
    r.coverage = fit.coverage;
    r.rmse_m = fit.rmse_m;
    r.confidence = fit.inlier_fraction * std::max(0.0, fit.coverage);
    const double top = PosedBounds(*c.model, fit.target_from_model).max().z();
    hand = count_hand(top);
    // What else is there: the new readings below a hand the part does not explain.
    const Pose model_from_found = fit.target_from_model.Inverse();
    int below = 0, near = 0;
    for (const Eigen::Vector3f& p : cloud.points) {
      if (p.z() > top + o_.hand_above_m) continue;
      ++below;
      const Eigen::Vector3f q = (model_from_found * p.cast<double>()).cast<float>();
      const int n = c.model->Nearest(q);
      near += n >= 0 && (c.model->points()[static_cast<size_t>(n)] - q).squaredNorm() < 0.005f * 0.005f;
    }
    r.explained = below ? static_cast<double>(near) / below : 0;
  };
  auto something_else = [&] {
    std::ostringstream os;
    os << "the " << r.part << " fits, but " << std::lround(100 * (1 - r.explained))
       << " % of the readings there are something else";
    return os.str();
  };
  auto within = [&] { return r.offset_m.norm() <= within_m && r.angle_deg * M_PI / 180 <= within_rad; };
  auto describe = [&](const std::string& what) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(1);
    os << what << ": off by " << r.offset_m.norm() * 1000 << " mm (" << r.offset_m.x() * 1000 << ", "
       << r.offset_m.y() * 1000 << ", " << r.offset_m.z() * 1000 << ") and " << r.angle_deg << " deg, confidence ";
    os.precision(2);
    os << r.confidence;
    return os.str();
  };

  // Since when the part found has been there. The frames left out for a hand over the part (the
  // hand letting go of it, then rising from it) show it there too when their readings below the
  // hand lie on it as closely as the pooled frames' do: the reading holds from the oldest of the
  // newest frames that all show it (a part still coming down in the hand lies millimetres off).
  auto held_since = [&] {
    if (all_start.empty()) return;
    const PlacementCandidate* c = nullptr;
    for (const PlacementCandidate& x : candidates)
      if (x.name == r.part && x.model) c = &x;
    if (!c) return;
    const Pose model_from_found = r.workbench_from_part.Inverse();
    const double top = PosedBounds(*c->model, r.workbench_from_part).max().z() + o_.held_above_m;
    const float near2 = static_cast<float>(o_.held_near_m * o_.held_near_m);
    auto share = [&](const Eigen::Vector3f* begin, const Eigen::Vector3f* end, int* n) {
      int near = 0;
      *n = 0;
      for (const Eigen::Vector3f* p = begin; p != end; ++p) {
        if (p->z() > top) continue;
        ++*n;
        const Eigen::Vector3f q = (model_from_found * p->cast<double>()).cast<float>();
        const int i = c->model->Nearest(q);
        near += i >= 0 && (c->model->points()[static_cast<size_t>(i)] - q).squaredNorm() < near2;
      }
      return *n ? static_cast<double>(near) / *n : 0.0;
    };
    int n = 0;
    const double pooled = share(cloud.points.data(), cloud.points.data() + cloud.points.size(), &n);
    r.first_frame_s = frames.back()->timestamp_s;
    for (size_t f = frames.size(); f-- > 0;) {
      if (!is_clear[f]) {
        const size_t end = f + 1 < frames.size() ? all_start[f + 1] : all_points.size();
        const double here = share(all_points.data() + all_start[f], all_points.data() + end, &n);
        if (n < o_.min_points || here < pooled - o_.held_slack) break;
      }
      r.first_frame_s = frames[f]->timestamp_s;
    }
  };

  // Within the tolerance: placed, unless the turn is not known (a lookalike explains nearly as much).
  auto placed_or_not = [&](const std::string& what) {
    if (!within()) return finish(Verdict::kWrongPose, describe(what));
    if (r.turn_margin < o_.min_turn_margin) {
      std::ostringstream os;
      os.setf(std::ios::fixed);
      os.precision(3);
      os << describe(what) << "; which way round it is cannot be told (the next turn explains only " << r.turn_margin
         << " less)";
      return finish(Verdict::kUnknown, os.str());
    }
    held_since();
    return finish(Verdict::kPlaced, describe(what));
  };
  registration::AlignOptions accept = o_.search;
  accept.min_inlier_fraction = o_.min_inlier_fraction;
  // A part with lookalike turns: the fit settles on the turn it starts from, so each is tried
  // from there, and the one that explains the most readings is taken. How much more it explains
  // than the next best is the margin the turn is known by.
  auto lookalikes = [&](const AlignReport& found, const PlacementCandidate& c) {
    if (c.symmetry.lookalike_deg.empty()) return;
    const PlacementReading first = r;
    const bool first_hand = hand;
    PlacementReading best = r;
    bool best_hand = hand;
    double second = -1;
    for (double deg : c.symmetry.lookalike_deg) {
      const Pose from = TurnedAboutMiddle(found.target_from_model, *c.model, deg);
      const AlignReport alt = registration::RefineIcp(*c.model, cloud, from, o_.icp, accept);
      if (!Accepted(alt, o_.min_coverage)) continue;
      r = first, hand = first_hand;
      take(alt, c);
      if (r.explained > best.explained) {
        second = std::max(second, best.explained);
        best = r, best_hand = hand;
      } else {
        second = std::max(second, r.explained);
      }
    }
    r = best, hand = best_hand;
    r.turn_margin = second < 0 ? 1.0 : r.explained - second;
  };
  const AlignReport fit = registration::RefineIcp(expected, cloud, target, o_.icp, accept);
  if (Accepted(fit, o_.min_coverage)) {
    take(fit, candidates[0]);
    lookalikes(fit, candidates[0]);
    if (hand) return finish(Verdict::kObstructed, describe("the " + r.part + " under a hand"));
    if (r.explained >= o_.min_explained) return placed_or_not("the " + r.part);
    if (!search) return finish(Verdict::kUnknown, something_else() + "; not searched");
  }
  // Another part found here before: fitted again from where it was.
  if (last && !last->part.empty() && last->part != candidates[0].name) {
    for (const PlacementCandidate& c : candidates) {
      if (c.name != last->part || !c.model) continue;
      const AlignReport again = registration::RefineIcp(*c.model, cloud, last->workbench_from_part, o_.icp, accept);
      if (!Accepted(again, o_.min_coverage)) break;
      r.turn_margin = 1;  // take() sets the rest
      take(again, c);
      lookalikes(again, c);
      if (hand) return finish(Verdict::kObstructed, describe("the " + r.part + " under a hand"));
      if (r.explained >= o_.min_explained)
        return finish(Verdict::kWrongPart,
                      describe("the " + r.part + " instead of the " + candidates[0].name + " (as found before)"));
      break;
    }
  }
  // Too few readings that no part fits for something to be there: stray ones (mixed pixels at the
  // edges of what stands round the place, the edge of a hand coming in).
  if (!hand && r.new_points < o_.min_unknown_points * r.frames) {
    std::ostringstream os;
    os << r.new_points << " new readings in " << r.frames << " frames where the " << candidates[0].name
       << " goes, fitting nothing (" << o_.min_unknown_points * r.frames << " make something there)";
    return finish(Verdict::kMissing, os.str());
  }
  if (!search) {
    return finish(hand ? Verdict::kObstructed : Verdict::kUnknown,
                  "the " + candidates[0].name + " does not fit from where it goes (" + fit.reason + "); not searched");
  }
  // The fit from the target failed: which candidate is it, and where? Not while most of what is
  // there is a hand (a search through an arm costs a second, and finds nothing to rely on).
  if (hand && 2 * r.hand_points > r.new_points) {
    return finish(Verdict::kObstructed,
                  std::to_string(r.hand_points) + " of the " + std::to_string(r.new_points) +
                      " new readings where the " + candidates[0].name + " goes are of a hand above it");
  }
  r.searched = true;
  // The pooled frames thinned to one reading per 2.5 mm voxel (a few thousand readings of a hand
  // and a part make a search cost seconds), with normals.
  Cloud sparse;
  sparse.timestamp_s = cloud.timestamp_s;
  sparse.viewpoint = cloud.viewpoint;
  for (int i : registration::VoxelSubsampleIndices(cloud.points, 0.0025))
    sparse.points.push_back(cloud.points[static_cast<size_t>(i)]);
  sparse.valid_in_region = static_cast<int>(sparse.points.size());
  registration::EstimateNormals(&sparse, 0.01, sparse.viewpoint);
  int best = -1;
  AlignReport best_fit;
  double best_confidence = 0;
  for (size_t c = 0; c < candidates.size(); ++c) {
    if (!candidates[c].model) continue;
    const AlignReport a = registration::AlignGlobal(*candidates[c].model, sparse, o_.search, o_.search_refine);
    const double confidence = a.inlier_fraction * std::max(0.0, a.coverage);
    if (Accepted(a, o_.min_coverage) && confidence >= o_.min_search_confidence && confidence > best_confidence) {
      best = static_cast<int>(c), best_fit = a, best_confidence = confidence;
    }
  }
  if (best < 0) {
    return finish(hand ? Verdict::kObstructed : Verdict::kUnknown,
                  std::to_string(cloud.points.size()) + " new readings where the " + candidates[0].name +
                      " goes, and none of the " + std::to_string(candidates.size()) + " parts fits them");
  }
  take(best_fit, candidates[static_cast<size_t>(best)]);
  lookalikes(best_fit, candidates[static_cast<size_t>(best)]);
  if (hand) return finish(Verdict::kObstructed, describe("the " + r.part + " under a hand"));
  if (r.explained < o_.min_explained) return finish(Verdict::kUnknown, something_else());
  if (best > 0) return finish(Verdict::kWrongPart, describe("the " + r.part + " instead of the " + candidates[0].name));
  return placed_or_not("the " + r.part + " (searched)");
}

}  // namespace sar::tracking
