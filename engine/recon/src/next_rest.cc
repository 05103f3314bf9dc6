// How to lay the part for the next pass (docs/scanning.md, "Two passes"): the turns an operator
// is asked for (upside down, or onto a side) are tried, the pass's carved mesh laid each way on
// the turntable's axis and seen from the pass's own views (a z-buffer of the mesh's vertices at
// a quarter of the sensor's resolution): the turn whose views see most of what the pass guessed
// is asked for.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "sar/assets/rests.h"
#include "scan_steps.h"

namespace sar::recon::scan {

namespace {

// Which of `points` (normals `normals`) the views see: nearest within 3 mm of the nearest vertex
// in their pixel, facing the view within 75 degrees, above the bench's cut.
std::vector<uint8_t> Shown(const std::vector<Eigen::Vector3f>& points,
                           const std::vector<Eigen::Vector3f>& normals,
                           const std::vector<Pose>& views,
                           const PinholeCamera& k,
                           double bench_cut_m) {
  constexpr int kScale = 4;
  const int w = std::max(1, k.width / kScale), h = std::max(1, k.height / kScale);
  const double fx = k.fx / kScale, fy = k.fy / kScale, cx = k.cx / kScale, cy = k.cy / kScale;
  const double facing = std::cos(75 * M_PI / 180);
  std::vector<uint8_t> shown(points.size(), 0);
  std::vector<float> front(static_cast<size_t>(w) * static_cast<size_t>(h));
  std::vector<int> pixel(points.size());
  std::vector<float> depth(points.size());
  for (const Pose& object_from_depth : views) {
    const Pose depth_from_object = object_from_depth.Inverse();
    std::fill(front.begin(), front.end(), std::numeric_limits<float>::max());
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d c = depth_from_object * points[i].cast<double>();
      pixel[i] = -1;
      if (c.z() <= 0.01) continue;
      const auto u = static_cast<int>(std::floor(fx * c.x() / c.z() + cx + 0.5));
      const auto v = static_cast<int>(std::floor(fy * c.y() / c.z() + cy + 0.5));
      if (u < 0 || v < 0 || u >= w || v >= h) continue;
      pixel[i] = v * w + u, depth[i] = static_cast<float>(c.z());
      float& f = front[static_cast<size_t>(pixel[i])];
      f = std::min(f, depth[i]);
    }
    const Eigen::Vector3d& eye = object_from_depth.translation();
    for (size_t i = 0; i < points.size(); ++i) {
      if (pixel[i] < 0 || shown[i] || points[i].z() < bench_cut_m) continue;
      if (depth[i] > front[static_cast<size_t>(pixel[i])] + 0.003f) continue;
      const Eigen::Vector3d to_eye = (eye - points[i].cast<double>()).normalized();
      if (normals[i].cast<double>().dot(to_eye) > facing) shown[i] = 1;
    }
  }
  return shown;
}

}  // namespace

RestSuggestion ChooseRest(const MeshPrimitive& mesh,
                          const std::vector<uint8_t>& seen,
                          const std::vector<Pose>& views,
                          const std::vector<int>& view_frames,
                          const PinholeCamera& k,
                          double bench_cut_m) {
  RestSuggestion out;
  if (mesh.positions.empty() || seen.size() != mesh.positions.size() || mesh.normals.size() != mesh.positions.size()) {
    out.reason = "the pass has no carved mesh to weigh its rests on";
    return out;
  }
  if (views.empty()) {
    out.reason = "the pass has no registered views";
    return out;
  }
  // Each vertex stands for a third of the faces round it.
  std::vector<double> area(mesh.positions.size(), 0);
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const Eigen::Vector3f &a = mesh.positions[mesh.indices[t]], &b = mesh.positions[mesh.indices[t + 1]],
                          &c = mesh.positions[mesh.indices[t + 2]];
    const double third = (b - a).cross(c - a).norm() / 6;
    for (int j = 0; j < 3; ++j) area[mesh.indices[t + static_cast<size_t>(j)]] += third;
  }
  double guessed = 0;
  for (size_t i = 0; i < seen.size(); ++i) guessed += seen[i] ? 0 : area[i];
  if (guessed <= 0) {
    out.reason = "the pass guessed nothing";
    return out;
  }
  // The turntable's axis (or the middle of the hand's path): under the mean of the views.
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();
  for (const Pose& v : views) axis += v.translation();
  axis /= static_cast<double>(views.size());
  axis.z() = 0;
  const Eigen::Vector3d centroid = VolumeCentroid(mesh);
  // The turns an operator is asked for: upside down, or onto one of the four sides of the part's
  // shadow from above (its principal axes), each settled onto the rest of the scanned part
  // nearest it (within 20 degrees; its share of drops), else onto the face it meets. A rest the
  // scan alone suggests is not asked for: where the scan guessed (its blocky base), the rests
  // are the guess's, and an operator cannot set a part down at a slant.
  Eigen::Vector2d mean2 = Eigen::Vector2d::Zero();
  double total = 0;
  for (size_t i = 0; i < area.size(); ++i)
    mean2 += area[i] * mesh.positions[i].head<2>().cast<double>(), total += area[i];
  mean2 /= std::max(total, 1e-12);
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  for (size_t i = 0; i < area.size(); ++i) {
    const Eigen::Vector2d q = mesh.positions[i].head<2>().cast<double>() - mean2;
    spread += area[i] * q * q.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(spread);
  const Eigen::Vector2d long_side = eig.eigenvectors().col(1), short_side = eig.eigenvectors().col(0);
  const std::vector<Eigen::Vector3d> turns = {Eigen::Vector3d::UnitZ(),
                                              {long_side.x(), long_side.y(), 0},
                                              {-long_side.x(), -long_side.y(), 0},
                                              {short_side.x(), short_side.y(), 0},
                                              {-short_side.x(), -short_side.y(), 0}};
  const std::vector<BenchRest> rests = BenchRests(mesh.positions, centroid, 0.002);
  std::vector<Eigen::Vector3f> laid(mesh.positions.size()), laid_normals(mesh.normals.size());
  std::vector<Eigen::Quaterniond> turn_of;
  std::vector<Eigen::Vector3d> shift_of;
  for (const Eigen::Vector3d& wanted : turns) {
    const BenchRest* near = nullptr;
    for (const BenchRest& rest : rests) {
      if (rest.down.dot(wanted) > std::cos(20 * M_PI / 180) &&
          (!near || rest.down.dot(wanted) > near->down.dot(wanted)))
        near = &rest;
    }
    const Eigen::Vector3d down = SettledDown(mesh.positions, near ? near->down : wanted);
    const Eigen::Quaterniond turn = LaidWithDown(down);
    const Eigen::Matrix3f r = turn.toRotationMatrix().cast<float>();
    float low = std::numeric_limits<float>::max();
    for (size_t i = 0; i < laid.size(); ++i) {
      laid[i] = r * (mesh.positions[i] - centroid.cast<float>());
      low = std::min(low, laid[i].z());
    }
    const Eigen::Vector3d shift = axis - Eigen::Vector3d(0, 0, low);
    for (size_t i = 0; i < laid.size(); ++i) laid[i] += shift.cast<float>(), laid_normals[i] = r * mesh.normals[i];
    const std::vector<uint8_t> shown = Shown(laid, laid_normals, views, k, bench_cut_m);
    double newly = 0;
    for (size_t i = 0; i < shown.size(); ++i) newly += shown[i] && !seen[i] ? area[i] : 0;
    out.candidates.push_back({down, near ? near->share : 0, newly / guessed});
    turn_of.push_back(turn), shift_of.push_back(shift);
  }
  // The one that shows most; within 3 points of it, upside down before a side, and a side that
  // more drops land on before one fewer do.
  size_t best = 0;
  for (size_t i = 1; i < out.candidates.size(); ++i) {
    if (out.candidates[i].guessed_shown > out.candidates[best].guessed_shown) best = i;
  }
  for (size_t i = 0; i < out.candidates.size(); ++i) {
    const RestSuggestion::Candidate &c = out.candidates[i], &b = out.candidates[best];
    if (c.guessed_shown < b.guessed_shown - 0.03) continue;
    if (i < best && (i == 0 || c.share >= b.share)) {
      best = i;
      break;
    }
  }
  out.ok = true;
  const RestSuggestion::Candidate& chosen = out.candidates[best];
  out.down = chosen.down, out.share = chosen.share, out.guessed_shown = chosen.guessed_shown;
  const Eigen::Quaterniond best_turn = turn_of[best];
  const Eigen::Vector3d best_shift = shift_of[best];
  // The picture: the mesh laid so, seen grey and guessed magenta.
  MeshPrimitive p = mesh;
  const Eigen::Matrix3f r = best_turn.toRotationMatrix().cast<float>();
  for (size_t i = 0; i < p.positions.size(); ++i) {
    p.positions[i] = r * (mesh.positions[i] - centroid.cast<float>()) + best_shift.cast<float>();
    p.normals[i] = r * mesh.normals[i];
  }
  p.colors.resize(p.positions.size());
  for (size_t i = 0; i < p.colors.size(); ++i)
    p.colors[i] = seen[i] ? Eigen::Vector4f(0.75f, 0.75f, 0.75f, 1) : Eigen::Vector4f(0.9f, 0.1f, 0.8f, 1);
  out.laid.source = "next rest";
  out.laid.primitives.push_back(std::move(p));
  // In words: which side goes down, named by the view that faced it.
  const Eigen::Vector3d d = out.down;
  char line[300];
  if (d.z() > 0.75) {
    std::snprintf(line, sizeof line, "upside down: the top as it stands now goes onto the bench");
  } else if (d.z() < -0.75) {
    std::snprintf(line, sizeof line, "as it stands now (no other rest shows more)");
  } else {
    const Eigen::Vector2d side = d.head<2>().normalized();
    size_t facing = 0;
    double most = -2;
    for (size_t i = 0; i < views.size(); ++i) {
      const Eigen::Vector2d to_view = (views[i].translation() - axis).head<2>().normalized();
      if (to_view.dot(side) > most) most = to_view.dot(side), facing = i;
    }
    std::snprintf(line,
                  sizeof line,
                  "%s: the side that faced the sensor at frame %d of this pass goes onto the bench",
                  std::abs(d.z()) < 0.35 ? "on its side" : "tipped over",
                  view_frames[facing]);
  }
  out.words = line;
  return out;
}

}  // namespace sar::recon::scan
