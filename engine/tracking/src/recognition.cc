#include "sar/tracking/recognition.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <future>
#include <sstream>

#include "sar/core/error.h"
#include "sar/registration/cloud.h"

namespace sar::tracking {

using registration::AlignReport;
using registration::Cloud;

RecognitionOptions::RecognitionOptions() {
  // Scored on the readings near the part only (the object may hold others), a hand in front of
  // it left out, and the same acceptance as the placement check's search.
  search.inlier_distance_m = 0.004;
  search.min_inlier_fraction = 0.5;
  search.max_rmse_m = 0.003;
  search.max_iterations = 5000;
  search.occluder_gap_m = 0.01;
  search.score_margin_m = 0.004;
  refine.max_distance_m = 0.01;
  refine.max_iterations = 30;
}

const char* ToString(RecognizedObject::Kind kind) {
  switch (kind) {
    case RecognizedObject::Kind::kPart:
      return "part";
    case RecognizedObject::Kind::kAmbiguous:
      return "ambiguous";
    case RecognizedObject::Kind::kUnknown:
      return "unknown";
  }
  return "?";
}

BenchRecognizer::BenchRecognizer(const PinholeCamera& k,
                                 const Pose& workbench_from_depth,
                                 std::vector<KnownPart> parts,
                                 RecognitionOptions options)
    : k_(k), workbench_from_depth_(workbench_from_depth), parts_(std::move(parts)), o_(options) {
  for (const KnownPart& p : parts_) {
    if (!p.model) throw InputError({"", 0, 0, "parts." + p.name}, "the part has no model to recognise it by");
  }
  rays_.resize(static_cast<size_t>(k.width) * k.height, Eigen::Vector3f::Constant(NAN));
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      const auto r = k.Unproject({x, y});
      if (r && r->z() > 0) rays_[static_cast<size_t>(y) * k.width + x] = (*r / r->z()).cast<float>();
    }
  }
}

void BenchRecognizer::SetBackground(const std::vector<const DepthFrame*>& frames) {
  background_mm_.assign(rays_.size(), 0);
  if (frames.empty()) return;
  std::vector<uint16_t> v;
  for (size_t i = 0; i < rays_.size(); ++i) {
    v.clear();
    for (const DepthFrame* f : frames) {
      SAR_CHECK_MSG(f->width == k_.width && f->height == k_.height, "a background frame of another size");
      if (f->depth_mm[i]) v.push_back(f->depth_mm[i]);
    }
    // A pixel that reads in fewer than half the frames has no background: anything there is new.
    if (2 * v.size() < frames.size()) continue;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    background_mm_[i] = v[v.size() / 2];
  }
}

namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

Eigen::AlignedBox3d BoxOf(const std::vector<Eigen::Vector3f>& points) {
  Eigen::AlignedBox3d b;
  for (const Eigen::Vector3f& p : points) b.extend(p.cast<double>());
  return b;
}

// One part's fit to an object's readings, and which of them it explains.
struct Fit {
  int part = -1;
  AlignReport report;
  double confidence = 0;
  std::vector<char> explained;
  int count = 0;
  /// Readings it does not explain beside it, as high as it (not what it stands on, nor a hand
  /// over it): the rest of a bigger thing it was fitted into.
  int beside = 0;
};

Fit Explain(const KnownPart& part, const Cloud& cloud, const AlignReport& a, double explained_m, double beside_m) {
  Fit f;
  f.report = a;
  f.confidence = a.inlier_fraction * std::max(0.0, a.coverage);
  f.explained.assign(cloud.points.size(), 0);
  const Pose model_from_workbench = a.target_from_model.Inverse();
  const float d2 = static_cast<float>(explained_m * explained_m);
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const Eigen::Vector3f q = (model_from_workbench * cloud.points[i].cast<double>()).cast<float>();
    const int n = part.model->Nearest(q);
    if (n >= 0 && (part.model->points()[static_cast<size_t>(n)] - q).squaredNorm() < d2) {
      f.explained[i] = 1;
      ++f.count;
    }
  }
  Eigen::AlignedBox3d box;
  const Eigen::AlignedBox3f b = part.model->bounds();
  for (int c = 0; c < 8; ++c)
    box.extend(a.target_from_model * b.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>());
  const Eigen::Vector3d grow(beside_m, beside_m, 0);
  const Eigen::AlignedBox3d zone(box.min() - grow + Eigen::Vector3d(0, 0, 0.003), box.max() + grow);
  for (size_t i = 0; i < cloud.points.size(); ++i)
    f.beside += !f.explained[i] && zone.contains(cloud.points[i].cast<double>());
  return f;
}

std::string Describe(const Eigen::AlignedBox3d& box, int points) {
  std::ostringstream os;
  const Eigen::Vector3d s = box.sizes() * 1000;
  os << points << " readings, " << std::lround(s.x()) << " x " << std::lround(s.y()) << " x " << std::lround(s.z())
     << " mm";
  return os.str();
}

}  // namespace

std::vector<Eigen::Vector3f> BenchRecognizer::Foreground(const DepthFrame& frame) const {
  SAR_CHECK_MSG(frame.width == k_.width && frame.height == k_.height, "a depth frame of another size");
  std::vector<Eigen::Vector3f> fg;
  const Eigen::Matrix3f rot = workbench_from_depth_.RotationMatrix().cast<float>();
  const Eigen::Vector3f trans = workbench_from_depth_.translation().cast<float>();
  const int bg_mm = static_cast<int>(std::lround(o_.background_m * 1000));
  for (size_t i = 0; i < rays_.size(); ++i) {
    const uint16_t mm = frame.depth_mm[i];
    if (mm == 0 || std::isnan(rays_[i].x())) continue;
    if (!background_mm_.empty() && background_mm_[i] && static_cast<int>(mm) > background_mm_[i] - bg_mm) continue;
    const Eigen::Vector3f p = rot * (rays_[i] * (mm * 0.001f)) + trans;
    if (p.z() < o_.bench_above_m) continue;
    fg.push_back(p);
  }
  std::vector<Eigen::Vector3f> thin;
  for (int i : registration::VoxelSubsampleIndices(fg, o_.voxel_m)) thin.push_back(fg[static_cast<size_t>(i)]);
  return thin;
}

BenchRecognition BenchRecognizer::Recognize(const DepthFrame& frame) const {
  BenchRecognition out;
  auto t0 = std::chrono::steady_clock::now();
  // The readings above the bench and in front of what stood on it when it was set up.
  const std::vector<Eigen::Vector3f> thin = Foreground(frame);
  out.foreground_points = static_cast<int>(thin.size());
  const Eigen::Vector3f viewpoint = workbench_from_depth_.translation().cast<float>();
  auto cloud_of = [&](const std::vector<Eigen::Vector3f>& from, const std::vector<int>& idx) {
    Cloud c;
    c.timestamp_s = frame.timestamp_s;
    c.viewpoint = viewpoint;
    for (int i : idx) c.points.push_back(from[static_cast<size_t>(i)]);
    c.valid_in_region = static_cast<int>(c.points.size());
    return c;
  };
  std::deque<Cloud> work;
  for (const std::vector<int>& c : registration::EuclideanClusters(thin, o_.cluster_m, o_.min_object_points))
    work.push_back(cloud_of(thin, c));
  out.clusters = static_cast<int>(work.size());
  out.segment_s = Since(t0);

  // Each object: the part that explains the most of it, then the rest (split again) in turn.
  std::deque<int> depth(work.size(), 0);  // parts found before in the object each came from
  while (!work.empty()) {
    Cloud cloud = std::move(work.front());
    work.pop_front();
    const int found_before = depth.front();
    depth.pop_front();
    const Eigen::AlignedBox3d box = BoxOf(cloud.points);
    const double extent = box.sizes().maxCoeff();
    auto t1 = std::chrono::steady_clock::now();
    registration::EstimateNormals(&cloud, o_.normal_radius_m, viewpoint);
    // Each part that could be this small or smaller, searched for (two at a time).
    std::vector<std::future<Fit>> jobs;
    for (size_t p = 0; p < parts_.size(); ++p) {
      const Eigen::Vector3f side = parts_[p].model->bounds().sizes();
      if (side.minCoeff() > extent + o_.size_slack_m) continue;
      jobs.push_back(std::async(std::launch::async, [&, p] {
        const AlignReport a = registration::AlignGlobal(*parts_[p].model, cloud, o_.search, o_.refine);
        Fit f = a.success && a.coverage >= 0 ? Explain(parts_[p], cloud, a, o_.explained_m, o_.beside_m) : Fit{};
        f.part = a.success && a.coverage >= 0 ? static_cast<int>(p) : -1;
        f.report = a;
        return f;
      }));
      if (jobs.size() % 2 == 0) jobs[jobs.size() - 2].wait();
    }
    std::vector<Fit> fits;
    for (auto& j : jobs) fits.push_back(j.get());
    out.search_s += Since(t1);
    auto t2 = std::chrono::steady_clock::now();
    // A fit with few readings beside it that it does not explain.
    auto alone = [&](const Fit& f) {
      return f.beside <= std::max(o_.min_object_points / 2.0, o_.max_beside * f.count);
    };
    // The best: the most readings explained, weighted by how sure.
    int best = -1;
    double best_score = 0;
    for (size_t i = 0; i < fits.size(); ++i) {
      const Fit& f = fits[i];
      if (f.part < 0 || f.confidence < o_.min_confidence) continue;
      if (!alone(f)) continue;
      const double score = f.count * f.confidence;
      if (score > best_score) best = static_cast<int>(i), best_score = score;
    }
    RecognizedObject o;
    o.box = box;
    o.points = static_cast<int>(cloud.points.size());
    if (best < 0) {
      // Nothing fits: unknown, unless it is the scatter left round a part found in this object.
      if (found_before == 0 || o.points >= 2 * o_.min_object_points) {
        std::ostringstream os;
        os << Describe(box, o.points) << ", and none of the " << parts_.size() << " parts fits them";
        double conf = 0;
        int beside = 0;
        for (const Fit& f : fits) {
          if (f.part >= 0 && f.confidence > conf)
            conf = f.confidence, o.runner_up = parts_[static_cast<size_t>(f.part)].name, beside = f.beside;
        }
        o.runner_up_confidence = conf;
        if (!o.runner_up.empty())
          os << " (the best: the " << o.runner_up << " at " << std::lround(100 * conf) << " %, " << beside
             << " readings beside it that it does not explain)";
        o.reason = os.str();
        out.objects.push_back(o);
      }
      out.decide_s += Since(t2);
      continue;
    }
    const Fit& b = fits[static_cast<size_t>(best)];
    const KnownPart& part = parts_[static_cast<size_t>(b.part)];
    o.part = part.name;
    o.workbench_from_part = b.report.target_from_model;
    o.confidence = b.confidence;
    o.inlier_fraction = b.report.inlier_fraction;
    o.coverage = b.report.coverage;
    o.rmse_m = b.report.rmse_m;
    o.turn_ambiguous = part.symmetry.order != 1;
    o.points = b.count;
    // The runner-up: another part's fit on most of the same readings.
    const Fit* other = nullptr;
    for (const Fit& f : fits) {
      if (f.part < 0 || f.part == b.part) continue;
      int both = 0;
      for (size_t i = 0; i < f.explained.size(); ++i) both += f.explained[i] && b.explained[i];
      if (2 * both < b.count) continue;
      if (!other || f.confidence * f.count > other->confidence * other->count) other = &f;
    }
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(2);
    os << "the " << part.name << ": " << b.count << " readings (" << b.beside << " beside), confidence " << b.confidence
       << " (inliers " << b.report.inlier_fraction << ", coverage " << b.report.coverage << ", rmse "
       << 1000 * b.report.rmse_m << " mm)";
    if (other) {
      o.runner_up = parts_[static_cast<size_t>(other->part)].name;
      o.runner_up_confidence = other->confidence;
      os << "; the " << o.runner_up << " fits at " << other->confidence;
    }
    const bool ambiguous = other && other->confidence >= o_.min_confidence && alone(*other) &&
                           other->confidence > b.confidence - o_.min_margin && 5 * other->count >= 4 * b.count;
    o.kind = ambiguous ? RecognizedObject::Kind::kAmbiguous : RecognizedObject::Kind::kPart;
    if (ambiguous) os << ": too near to tell them apart";
    o.reason = os.str();
    // The part's readings' box.
    o.box = Eigen::AlignedBox3d();
    std::vector<int> rest;
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      if (b.explained[i])
        o.box.extend(cloud.points[i].cast<double>());
      else
        rest.push_back(static_cast<int>(i));
    }
    out.objects.push_back(o);
    // What the part does not explain: the object's other parts, a hand holding it, scatter.
    if (found_before + 1 < o_.max_parts_per_object && static_cast<int>(rest.size()) >= o_.min_object_points) {
      const Cloud left = cloud_of(cloud.points, rest);
      for (const std::vector<int>& c :
           registration::EuclideanClusters(left.points, o_.cluster_m, o_.min_object_points)) {
        work.push_back(cloud_of(left.points, c));
        depth.push_back(found_before + 1);
      }
    }
    out.decide_s += Since(t2);
  }
  return out;
}

}  // namespace sar::tracking
