#include "verifier.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "sar/assets/mesh.h"
#include "sar/core/error.h"

namespace sar::session {
namespace {

constexpr size_t kPooled = 15;     // frames pooled in a check: half a second at 30 fps
constexpr size_t kMinPooled = 6;   // the first check of a step: a fifth of a second
constexpr int kEvery = 3;          // a check every this many frames (10 a second)
constexpr double kSearchS = 1.0;   // a search for the candidates at most this often
constexpr int kPickReadings = 30;  // readings of a hand in a bin's zone that count as a pick

std::string Fixed(double v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

StepVerifier::StepVerifier(const lesson::Lesson& lesson, const rig::Rig& rig, const std::string& cache_dir)
    : lesson_(lesson), check_(rig.depth.intrinsics, rig.depth.workbench_from_device), rig_(rig) {
  for (const lesson::Part& p : lesson.parts) {
    if (p.mesh.empty()) continue;
    registration::ModelOptions mo;
    mo.up_in_model = registration::ModelOptions::UpFrom(p.workbench_from_part);
    const auto model = registration::Model::Prepare(LoadMesh(p.mesh), p.scale, mo, cache_dir);
    models_[p.name] = {p.name, model, tracking::FindTurnSymmetry(*model)};
  }
  const PinholeCamera& k = rig.depth.intrinsics;
  for (int y = 0; y < k.height; y += 2) {
    for (int x = 0; x < k.width; x += 2) {
      const auto ray = k.Unproject({x, y});
      if (ray && ray->z() > 0)
        rays_.emplace_back(static_cast<size_t>(y) * k.width + x, (*ray / ray->z()).cast<float>());
    }
  }
}

void StepVerifier::OnStepChange() {
  frames_.clear();
  new_picks_.clear();
  bin_base_.clear();
  last_.clear();
  since_check_ = 0;
  held_ = 0;
  picked_.clear();
}

std::vector<std::string> StepVerifier::TakePicks() {
  std::vector<std::string> out;
  out.swap(new_picks_);
  return out;
}

void StepVerifier::Confirmed(const Verdict& v) {
  if (!v.part.empty() && v.kind == "placed") assembled_[v.part] = v.workbench_from_seen;
}

Pose StepVerifier::WhereItGoes(const lesson::Evidence& e, const std::map<std::string, Pose>& poses) const {
  Pose parent = lesson_.FindPart(e.relative_to)->workbench_from_part;
  if (auto t = poses.find(e.relative_to); t != poses.end())
    parent = t->second;
  else if (auto a = assembled_.find(e.relative_to); a != assembled_.end())
    parent = a->second;
  return parent * e.parent_from_part;
}

Verdict StepVerifier::Judge(const lesson::Evidence& e, const std::map<std::string, Pose>& poses, bool search) {
  Verdict v;
  v.part = e.part;
  switch (e.kind) {
    case lesson::Evidence::Kind::kPick: {
      const lesson::Bin* bin = lesson_.FindBin(e.bin);
      v.kind = picked_[e.bin] ? "picked" : "waiting";
      v.held_since_s = 0;  // from the check on
      v.satisfied = picked_[e.bin];
      if (!v.satisfied) v.message = "take it from " + (bin ? bin->label : e.bin);
      v.json = nlohmann::json{{"evidence", "pick"}, {"bin", e.bin}, {"picked", v.satisfied}}.dump();
      return v;
    }
    case lesson::Evidence::Kind::kAll:
    case lesson::Evidence::Kind::kAny: {
      const bool all = e.kind == lesson::Evidence::Kind::kAll;
      std::vector<Verdict> each;
      nlohmann::json leaves = nlohmann::json::array();
      for (const lesson::Evidence& x : e.of) {
        each.push_back(Judge(x, poses, search));
        leaves.push_back(nlohmann::json::parse(each.back().json));
      }
      const auto ok = [](const Verdict& w) { return w.satisfied; };
      const bool satisfied =
          all ? std::all_of(each.begin(), each.end(), ok) : std::any_of(each.begin(), each.end(), ok);
      // What to tell: the first that holds (any, when one does); else the first that fails with a
      // problem the operator can put right, else the first that fails and can be seen, else the
      // first that fails. A hand over one part does not hide what is wrong with another (a shaft
      // standing high over its bearing reads as a hand there).
      auto first = [&](auto pred) { return std::find_if(each.begin(), each.end(), pred); };
      auto lead = each.end();
      if (!all) lead = first([](const Verdict& w) { return w.satisfied; });
      if (lead == each.end())
        lead = first([](const Verdict& w) { return !w.satisfied && !w.paused && !w.problem.empty(); });
      if (lead == each.end()) lead = first([](const Verdict& w) { return !w.satisfied && !w.paused; });
      if (lead == each.end()) lead = first([](const Verdict& w) { return !w.satisfied; });
      v = lead != each.end() ? *lead : each.front();
      v.paused = !satisfied && v.paused;
      v.satisfied = satisfied;
      if (all && satisfied) {  // all hold since the last of them began to
        for (const Verdict& w : each) v.held_since_s = std::max(v.held_since_s, w.held_since_s);
      }
      if (satisfied) v.message.clear();
      v.json = nlohmann::json{{"evidence", all ? "all" : "any"}, {"of", leaves}}.dump();
      return v;
    }
    default:
      break;
  }
  // A part at its pose, or not there.
  const auto m = models_.find(e.part);
  SAR_CHECK_MSG(m != models_.end(), "no model of " << e.part);
  std::vector<tracking::PlacementCandidate> candidates = {m->second};
  for (const lesson::Part& p : lesson_.parts) {
    if (p.name == e.part || !p.assembled || assembled_.count(p.name) || !models_.count(p.name)) continue;
    candidates.push_back(models_.at(p.name));
  }
  std::vector<tracking::KnownSurface> assembly;
  for (const auto& [name, pose] : poses)
    if (name != e.part && models_.count(name)) assembly.push_back({models_.at(name).model, pose});
  for (const auto& [name, pose] : assembled_)
    if (name != e.part && models_.count(name)) assembly.push_back({models_.at(name).model, pose});
  // The other parts the step puts in place, where they go: a shaft through a bearing is not the
  // bearing's business.
  for (const lesson::Evidence* other : step_parts_) {
    if (other->part == e.part || assembled_.count(other->part) || !models_.count(other->part)) continue;
    assembly.push_back({models_.at(other->part).model, WhereItGoes(*other, poses)});
  }
  std::vector<const DepthFrame*> pooled;
  for (const DepthFrame& f : frames_) pooled.push_back(&f);
  const Pose target = WhereItGoes(e, poses);
  auto last = last_.find(e.part);
  const tracking::PlacementReading r = check_.Check(pooled,
                                                    candidates,
                                                    target,
                                                    e.within_mm / 1000,
                                                    e.within_deg * M_PI / 180,
                                                    assembly,
                                                    search,
                                                    last != last_.end() ? &last->second : nullptr);
  if (!r.part.empty()) {
    last_[e.part] = r;
  } else if (r.verdict == tracking::PlacementReading::Verdict::kMissing) {
    last_.erase(e.part);
  }
  using V = tracking::PlacementReading::Verdict;
  v.kind = tracking::ToString(r.verdict);
  v.seen = r.part;
  v.error_mm = r.offset_m.norm() * 1000;
  v.error_deg = r.angle_deg;
  v.confidence = r.confidence;
  v.workbench_from_seen = r.workbench_from_part;
  v.workbench_from_target = target;
  v.held_since_s = r.first_frame_s;
  const lesson::Part* part = lesson_.FindPart(e.part);
  const lesson::Bin* bin = part && !part->bin.empty() ? lesson_.FindBin(part->bin) : nullptr;
  const bool absent = e.kind == lesson::Evidence::Kind::kAbsent;
  switch (r.verdict) {
    case V::kPlaced:
      v.satisfied = !absent;
      if (absent) v.message = "take the " + e.part + " off";
      break;
    case V::kWrongPose: {
      const double within = e.within_mm / 1000;
      const Eigen::Vector3d& o = r.offset_m;
      if (o.z() > within && o.head<2>().norm() <= within && r.angle_deg <= e.within_deg) {
        v.message =
            "the " + e.part + " is not seated: it stands " + Fixed(o.z() * 1000, 0) + " mm high - press it down";
        v.problem = "not_seated";
      } else if (r.angle_deg > e.within_deg && o.head<2>().norm() <= 2 * within) {
        v.problem = "turned";
        if (r.tilt_deg * r.tilt_deg > 0.5 * r.angle_deg * r.angle_deg) {
          // Mostly askew, not turned: it sits on something.
          v.message = "the " + e.part + " is tilted by " + Fixed(r.tilt_deg, 0) + " degrees - set it down flat";
          v.problem = "not_seated";
        } else {
          // Past 10 degrees to 5: the operator turns it by eye, and the words do not flicker.
          const double a = r.angle_deg < 10 ? std::round(r.angle_deg) : 5 * std::round(r.angle_deg / 5);
          v.message = "the " + e.part + " is turned by " + Fixed(a, 0) + " degrees - turn it to the outline";
        }
        // The turn about the vertical that brings it to where it goes, the shorter way round.
        const Eigen::Matrix3d rel = target.RotationMatrix() * r.workbench_from_part.RotationMatrix().transpose();
        v.turn_deg = std::atan2(rel(1, 0), rel(0, 0)) * 180 / M_PI;
      } else {
        v.problem = "offset";
        v.message =
            "the " + e.part + " is " + Fixed(o.norm() * 1000, 0) + " mm off its place - move it onto the outline";
      }
      v.satisfied = absent;
      break;
    }
    case V::kWrongPart:
      v.message = "this is the " + r.part + ": the " + e.part + (bin ? " is in " + bin->label : " goes here");
      if (bin) v.bin = bin->name;
      v.problem = "wrong_part";
      v.satisfied = absent;
      break;
    case V::kMissing:
      v.satisfied = absent;
      if (!absent && assembled_.count(e.part)) {
        // Seen in place at an earlier step, and hidden now by what went on since (a bearing
        // under the shaft's gear): still there.
        v.kind = "hidden";
        v.satisfied = true;
      } else if (!absent) {
        v.kind = "waiting";
        v.message = "put the " + e.part + " on its place" + (bin ? std::string(" (from ") + bin->label + ")" : "");
        v.problem = "missing";
        if (bin) v.bin = bin->name;
      }
      break;
    case V::kObstructed:
      v.paused = true;
      v.message = "hand over the assembly: checking the " + e.part + " when it is clear";
      break;
    case V::kUnknown:
      v.message = "something that is not the " + e.part + " is where it goes - take it away";
      v.problem = "unknown";
      break;
  }
  if (v.satisfied || absent) v.problem.clear();
  nlohmann::json j = {{"evidence", absent ? "absent" : "part"},
                      {"part", e.part},
                      {"verdict", v.kind},
                      {"seen", r.part},
                      {"error_mm", std::round(v.error_mm * 100) / 100},
                      {"error_deg", std::round(v.error_deg * 100) / 100},
                      {"offset_mm",
                       {std::round(r.offset_m.x() * 1e5) / 100,
                        std::round(r.offset_m.y() * 1e5) / 100,
                        std::round(r.offset_m.z() * 1e5) / 100}},
                      {"confidence", std::round(r.confidence * 1000) / 1000},
                      {"new_points", r.new_points},
                      {"hand_points", r.hand_points},
                      {"frames", r.frames},
                      {"searched", r.searched},
                      {"ms", std::round(r.seconds * 1e4) / 10},
                      {"reason", r.reason}};
  v.json = j.dump();
  return v;
}

bool StepVerifier::Add(const DepthFrame& frame, int step, const std::map<std::string, Pose>& poses, Verdict* out) {
  if (step != step_) {
    step_ = step;
    OnStepChange();
  }
  const lesson::Step& s = lesson_.steps[static_cast<size_t>(step)];
  if (s.confirm.kind != lesson::Confirmation::Kind::kEvidence) return false;
  frames_.push_back(frame);
  while (frames_.size() > kPooled) frames_.pop_front();
  // The hand in a bin's zone (every frame: a reach into a bin is short): the bins a pick asks
  // for, and those the step's parts come from (the pick part of the cycle time).
  std::vector<const lesson::Evidence*> stack = {&s.confirm.evidence};
  step_parts_.clear();
  std::vector<std::string> bins;
  while (!stack.empty()) {
    const lesson::Evidence* e = stack.back();
    stack.pop_back();
    for (const lesson::Evidence& x : e->of) stack.push_back(&x);
    if (e->kind == lesson::Evidence::Kind::kPart) {
      step_parts_.push_back(e);
      const lesson::Part* p = lesson_.FindPart(e->part);
      if (p && !p->bin.empty()) bins.push_back(p->bin);
    }
    if (e->kind == lesson::Evidence::Kind::kPick) bins.push_back(e->bin);
  }
  for (const std::string& name : bins) {
    if (picked_[name]) continue;
    const lesson::Bin* bin = lesson_.FindBin(name);
    if (!bin) continue;
    const Pose bin_from_workbench = bin->placement.workbench_from_panel.Inverse();
    const Eigen::Vector2d half = bin->placement.size_mm / 2000.0;
    const double z0 = bin->height_mm / 1000 + 0.02, z1 = z0 + 0.25;
    int readings = 0;
    const Pose bin_from_depth = bin_from_workbench * rig_.depth.workbench_from_device;
    // What stands in the bin at the step's first frame (a shaft upright in it rises above its
    // walls): a hand is what rises 3 cm above that.
    std::vector<float>& base = bin_base_[name];
    const bool first = base.empty();
    if (first) base.assign(rays_.size(), -1.0f);
    for (size_t r = 0; r < rays_.size(); ++r) {
      const auto& [i, ray] = rays_[r];
      const uint16_t mm = frame.depth_mm[i];
      if (mm == 0) continue;
      const Eigen::Vector3d p = bin_from_depth * (ray.cast<double>() * (mm / 1000.0));
      if (std::abs(p.x()) >= half.x() || std::abs(p.y()) >= half.y()) continue;
      if (first) {
        base[r] = static_cast<float>(p.z());
        continue;
      }
      readings += p.z() > z0 && p.z() < z1 && p.z() > base[r] + 0.03;
    }
    if (readings * 4 >= kPickReadings) {  // every other pixel each way: a quarter
      picked_[name] = true;
      new_picks_.push_back(name);
    }
  }
  // After the first check that holds, the next one comes at the next frame: a step confirmed by
  // two in a row waits a frame for its second, not a third of a second.
  if (++since_check_ < (held_ == 1 ? 1 : kEvery) || frames_.size() < kMinPooled) return false;
  since_check_ = 0;
  const bool search = frame.timestamp_s - last_search_s_ >= kSearchS;
  *out = Judge(s.confirm.evidence, poses, search);
  held_ = out->satisfied ? held_ + 1 : 0;
  if (search && out->json.find("\"searched\":true") != std::string::npos) last_search_s_ = frame.timestamp_s;
  return true;
}

}  // namespace sar::session
