// Which part is which on a cluttered bench? (docs/recognition.md; issue #11.) Scenes on the
// realistic twin: six known parts (the gearbox's housing, bearing, shaft and cover, an M12 bolt and
// an angle bracket) lying on the bench on any face they can rest on, in the bins, or pressed onto the housing;
// two tools from four (a screwdriver, a spanner, a mug, a carton) that are no part; a hand over a
// part in half of them. The runtime believes its calibration and knows the bench as set up (the
// bins, no parts) from a second of frames; the truth is the twin's. For each scene, half a second
// of frames of the still bench pooled into one (sar::StillDepth) is recognised by
// tracking::BenchRecognizer and, with --peer, by PCL's stock pipeline
// (seed 003's: VFH for which part, ISS keypoints + SHOT + RANSAC for the pose, then ICP; see
// pcl_recognition.h), on the same frame and the same objects. A part less than 30 % in view (the
// bearing under the shaft's gear) is counted apart and not scored.
// Prints: identity per part (right, confused, ambiguous, unknown, not found) as a confusion
// matrix, the pose error of the right ones (ADD, or ADD-S for the parts that look the same
// turned: bearing, shaft, bolt), how often a tool or the hand was taken for a part, and the time
// per frame split into segmentation, search and decision; then the time for 1, 3 and 6 parts.
// With --ppf, also by point-pair features as PCL implements them (Drost et al. 2010:
// pcl::PPFRegistration, see ppf_recognition.h), on the same frame and clusters.
// Usage: recognition_bench [scenes, default 100] [seed, default 3] [--peer] [--peer-only] [--ppf]
//                          [--ppf-only] [--ppf-score S] [--ppf-step N] [--no-timing] [--only K]
// --peer-only runs PCL's stock pipeline alone (its column again after a change to the foreground
// both share, in minutes), --ppf-only PCL's point-pair features alone; --ppf-score and
// --ppf-step set the score that names a part and every how many scene points is a reference
// (PpfSettings; chosen on seed 1, reported on seed 3). --no-timing leaves out the time by parts.
// --only K recognises scene K alone (the scenes before it are drawn, not recognised, so that it is
// the same scene) and skips the timing; with SAR_RECOGNITION_VERBOSE=1, to look at one miss.
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/surface/convex_hull.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <string>

#include "bench_tools.h"
#include "pcl_recognition.h"
#include "ppf_recognition.h"
#include "sar/assets/image.h"
#include "sar/assets/mesh.h"
#include "sar/assets/primitives.h"
#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/recognition.h"

using namespace sar;
using namespace sar::tracking;
using sar::bench::kTools;
using sar::bench::Tool;

namespace {

const std::vector<std::string> kParts = {"housing", "bearing", "shaft", "cover", "bolt", "bracket"};
// What looks the same turned (from how make_demo_content makes them, not from the recognizer's
// own symmetry finder): their pose error is ADD-S, the others' ADD.
const std::map<std::string, bool> kSymmetric = {
    {"housing", false}, {"bearing", true}, {"shaft", true}, {"cover", false}, {"bolt", true}, {"bracket", false}};

// The posed model's points (workbench frame) of a pose.
Eigen::AlignedBox3d PosedBox(const registration::Model& m, const Pose& pose) {
  Eigen::AlignedBox3d b;
  for (const Eigen::Vector3f& p : m.points()) b.extend(pose * p.cast<double>());
  return b;
}

// ADD (mean distance of the model's points between the two poses) or ADD-S (to the nearest point
// of the model at the other pose), mm.
double PoseError(const registration::Model& m, const Pose& truth, const Pose& est, bool symmetric) {
  const Pose rel = truth.Inverse() * est;  // model points at est, in the model frame at truth
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < m.points().size(); i += 2) {
    const Eigen::Vector3d p = m.points()[i].cast<double>();
    const Eigen::Vector3d q = rel * p;
    double d = (q - p).norm();
    if (symmetric) {
      const int j = m.Nearest(q.cast<float>());
      d = j < 0 ? d : (m.points()[static_cast<size_t>(j)].cast<double>() - q).norm();
    }
    sum += d;
    ++n;
  }
  return n ? 1000 * sum / n : 0;
}

// A way a thing can lie on a flat bench: a face of its convex hull that its centre stands over,
// and how often a dropped part lands on it (the solid angle the face takes up seen from the
// centre). The centre is its surface's, near enough its mass's for these parts.
struct RestingFace {
  Eigen::Vector3d down;  ///< the face's normal out of the part, model frame
  double weight = 0;
};

std::vector<RestingFace> RestingFaces(const registration::Model& m) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : m.points()) {
    cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
    centre += p.cast<double>();
  }
  centre /= static_cast<double>(m.points().size());
  pcl::ConvexHull<pcl::PointXYZ> hull;
  hull.setInputCloud(cloud);
  hull.setDimension(3);
  pcl::PointCloud<pcl::PointXYZ> v;
  std::vector<pcl::Vertices> triangles;
  hull.reconstruct(v, triangles);
  struct Face {
    Eigen::Vector3d n;
    double d = 0, omega = 0;
    bool holds = false;
  };
  std::vector<Face> faces;  // the triangles of one plane together
  for (const pcl::Vertices& t : triangles) {
    if (t.vertices.size() < 3) continue;
    auto at = [&](int i) {
      const pcl::PointXYZ& q = v[t.vertices[static_cast<size_t>(i)]];
      return Eigen::Vector3d(q.x, q.y, q.z);
    };
    const Eigen::Vector3d a = at(0), b = at(1), c = at(2);
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-12) continue;
    n.normalize();
    if (n.dot(a - centre) < 0) n = -n;
    // Its solid angle from the centre (van Oosterom and Strackee 1983).
    const Eigen::Vector3d ra = a - centre, rb = b - centre, rc = c - centre;
    const double la = ra.norm(), lb = rb.norm(), lc = rc.norm();
    const double omega = 2 * std::atan2(std::abs(ra.dot(rb.cross(rc))),
                                        la * lb * lc + ra.dot(rb) * lc + ra.dot(rc) * lb + rb.dot(rc) * la);
    // Whether the centre stands over it: its foot on the plane inside the triangle.
    const Eigen::Vector3d foot = centre - (n.dot(centre) - n.dot(a)) * n;
    const double s0 = (b - a).cross(foot - a).dot(n), s1 = (c - b).cross(foot - b).dot(n),
                 s2 = (a - c).cross(foot - c).dot(n);
    const bool holds = (s0 >= 0 && s1 >= 0 && s2 >= 0) || (s0 <= 0 && s1 <= 0 && s2 <= 0);
    Face* same = nullptr;
    for (Face& f : faces)
      if (f.n.dot(n) > std::cos(3 * M_PI / 180) && std::abs(f.d - n.dot(a)) < 0.001) same = &f;
    if (!same) {
      faces.push_back({n, n.dot(a), 0, false});
      same = &faces.back();
    }
    same->omega += omega;
    same->holds = same->holds || holds;
  }
  std::vector<RestingFace> out;
  for (const Face& f : faces)
    if (f.holds) out.push_back({f.n, f.omega});
  return out;
}

struct Placed {
  std::string name;
  Pose pose;
  Eigen::AlignedBox3d box;
  bool part = false;
  double visible = 1;  ///< of what an ideal sensor would see of it alone, the share the sensor sees in the scene
};

// A part less in view than this (the bearing under the shaft's gear, a part under a hand, a dark
// face that returns too little light) is no test of recognition: it is counted apart, not scored.
constexpr double kMinVisible = 0.3;
constexpr int kPooled = 15;  // frames of a still bench (half a second) pooled into the one recognised

// The model points of a posed thing that face the sensor and that a depth frame shows: a reading
// within 6 mm of the point's depth at its pixel (the score's truth, not the recognizer's).
int SeenPoints(const registration::Model& m,
               const Pose& workbench_from_model,
               const rig::Rig& rig,
               const DepthFrame& f) {
  const Pose device_from_model = rig.depth.workbench_from_device.Inverse() * workbench_from_model;
  const Eigen::Vector3d eye = device_from_model.Inverse().translation();  // the sensor, model frame
  int seen = 0;
  for (size_t i = 0; i < m.points().size(); ++i) {
    const Eigen::Vector3d p = m.points()[i].cast<double>();
    if (m.normals()[i].cast<double>().dot(eye - p) <= 0) continue;
    const Eigen::Vector3d q = device_from_model * p;
    if (q.z() <= 0) continue;
    const Eigen::Vector2d px = rig.depth.intrinsics.Project(q);
    const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
    if (x < 0 || y < 0 || x >= f.width || y >= f.height) continue;
    const uint16_t mm = f.at(x, y);
    seen += mm > 0 && std::abs(mm - q.z() * 1000) < 6;
  }
  return seen;
}

// What one pipeline made of one scene, against the truth.
struct Tally {
  std::map<std::string, std::map<std::string, int>> confusion;  // truth -> said
  std::vector<double> error_mm, frame_s, segment_s, search_s, decide_s;
  int frames = 0, frames_all_right = 0, hidden = 0, objects_false_part = 0, unknown_objects = 0, no_pose = 0,
      turn_unknown = 0;
  std::map<std::string, std::vector<double>> error_by_part;
};

// Scores the objects a pipeline reported against the truth of the scene. Each object goes to the
// thing whose box (grown by a centimetre) holds the middle of its readings: the one of its own
// name if there is one, else the nearest. A part is right when an object there names it; its pose
// error is that object's. What an object that names another part, or none, says of it is the
// confusion.
void Score(const std::vector<RecognizedObject>& objects,
           const std::vector<Placed>& truth,
           const std::map<std::string, std::shared_ptr<const registration::Model>>& models,
           Tally* t,
           const std::vector<Eigen::Vector3f>* foreground = nullptr) {
  std::vector<std::vector<size_t>> at(truth.size());
  for (size_t o = 0; o < objects.size(); ++o) {
    const RecognizedObject& x = objects[o];
    if (x.kind == RecognizedObject::Kind::kUnknown) ++t->unknown_objects;
    const Eigen::Vector3d c = x.box.center();
    int pick = -1;
    double best = 1e9;
    for (size_t i = 0; i < truth.size(); ++i) {
      Eigen::AlignedBox3d g = truth[i].box;
      g.extend(g.max() + Eigen::Vector3d::Constant(0.01)), g.extend(g.min() - Eigen::Vector3d::Constant(0.01));
      if (!g.contains(c)) continue;
      const double d = (truth[i].box.center() - c).head<2>().norm() - (truth[i].name == x.part ? 1.0 : 0.0);
      if (d < best) best = d, pick = static_cast<int>(i);
    }
    if (pick < 0) {
      if (x.kind == RecognizedObject::Kind::kPart) ++t->confusion["(nothing)"][x.part], ++t->objects_false_part;
      continue;
    }
    at[static_cast<size_t>(pick)].push_back(o);
  }
  bool all = true;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (truth[i].part && truth[i].visible < kMinVisible) {
      ++t->hidden;
      if (std::getenv("SAR_RECOGNITION_VERBOSE"))
        std::printf("  hidden: the %s, %.0f %% in view\n", truth[i].name.c_str(), 100 * truth[i].visible);
      continue;
    }
    std::string said = "not found";
    const RecognizedObject* right = nullptr;
    for (size_t o : at[i]) {
      const RecognizedObject& x = objects[o];
      if (x.kind == RecognizedObject::Kind::kPart && x.part == truth[i].name && !right) {
        right = &x;
        continue;
      }
      if (x.kind == RecognizedObject::Kind::kPart) t->objects_false_part += truth[i].part ? 0 : 1;
      if (said == "not found") said = x.kind == RecognizedObject::Kind::kPart ? x.part : ToString(x.kind);
    }
    if (right) {
      said = truth[i].name;
      if (right->rmse_m >= 0) {
        // A pose whose turn is reported as unknown claims no turn: its error is ADD-S.
        const double e = PoseError(
            *models.at(said), truth[i].pose, right->workbench_from_part, kSymmetric.at(said) || right->turn_ambiguous);
        t->turn_unknown += right->turn_ambiguous && !kSymmetric.at(said);
        t->error_mm.push_back(e);
        t->error_by_part[said].push_back(e);
        if (std::getenv("SAR_RECOGNITION_VERBOSE") && e > 5) {
          const Pose rel = truth[i].pose.Inverse() * right->workbench_from_part;
          const Eigen::AngleAxisd aa(rel.RotationMatrix());
          const Eigen::Vector3d up = truth[i].pose.RotationMatrix().col(2);
          std::printf(
              "  %s: error %.1f mm, off by %.0f deg about (%.2f %.2f %.2f) of the model; its z is (%.2f %.2f %.2f) on "
              "the bench; %s\n",
              said.c_str(),
              e,
              aa.angle() * 180 / M_PI,
              aa.axis().x(),
              aa.axis().y(),
              aa.axis().z(),
              up.x(),
              up.y(),
              up.z(),
              right->reason.c_str());
        }
      } else {
        ++t->no_pose;
      }
    }
    ++t->confusion[truth[i].name][said];
    if (truth[i].part) all = all && said == truth[i].name;
    if (std::getenv("SAR_RECOGNITION_VERBOSE") && truth[i].part && said != truth[i].name) {
      const Eigen::Vector3d up = truth[i].pose.RotationMatrix().col(2);
      const Eigen::Vector3d c = truth[i].box.center() * 1000;
      std::printf("  miss: the %s at %4.0f %4.0f %4.0f, its z (%.2f %.2f %.2f), %.0f %% in view, said %s",
                  truth[i].name.c_str(),
                  c.x(),
                  c.y(),
                  c.z(),
                  up.x(),
                  up.y(),
                  up.z(),
                  100 * truth[i].visible,
                  said.c_str());
      if (foreground) {
        // What the recognizer had of it: its foreground readings, and the sizes of the clusters
        // (12 mm) they fall in.
        Eigen::AlignedBox3d g = truth[i].box;
        g.extend(g.max() + Eigen::Vector3d::Constant(0.003)), g.extend(g.min() - Eigen::Vector3d::Constant(0.003));
        int in = 0;
        for (const Eigen::Vector3f& q : *foreground) in += g.contains(q.cast<double>());
        std::printf(" [%d readings in its box; clusters", in);
        for (const std::vector<int>& cluster : registration::EuclideanClusters(*foreground, 0.012, 1)) {
          int mine = 0;
          for (int k : cluster) mine += g.contains((*foreground)[static_cast<size_t>(k)].cast<double>());
          if (mine) std::printf(" %d/%zu", mine, cluster.size());
        }
        std::printf("]");
      }
      for (size_t o : at[i]) std::printf(" | %s", objects[o].reason.c_str());
      std::printf("\n");
    }
  }
  ++t->frames;
  t->frames_all_right += all;
}

void Print(const char* title, const Tally& t) {
  std::vector<std::string> cols = kParts;
  for (const char* c : {"ambiguous", "unknown", "not found"}) cols.emplace_back(c);
  std::printf("\n%s: %d frames\n%-12s", title, t.frames, "truth\\said");
  for (const std::string& c : cols) std::printf(" %9.9s", c.c_str());
  std::printf("\n");
  std::vector<std::string> rows = kParts;
  for (const std::string& tool : kTools) rows.push_back(tool);
  rows.emplace_back("hand");
  rows.emplace_back("(nothing)");
  int right = 0, all = 0;
  for (const std::string& r : rows) {
    if (!t.confusion.count(r)) continue;
    std::printf("%-12s", r.c_str());
    for (const std::string& c : cols) {
      const auto it = t.confusion.at(r).find(c);
      std::printf(" %9d", it == t.confusion.at(r).end() ? 0 : it->second);
    }
    std::printf("\n");
    if (std::find(kParts.begin(), kParts.end(), r) != kParts.end()) {
      for (const auto& [c, n] : t.confusion.at(r)) all += n, right += c == r ? n : 0;
    }
  }
  int tools = 0, tools_as_part = 0;
  for (const auto& [r, m] : t.confusion) {
    if (std::find(kParts.begin(), kParts.end(), r) != kParts.end()) continue;
    for (const auto& [c, n] : m) {
      if (r != "(nothing)") tools += n;
      tools_as_part += std::find(kParts.begin(), kParts.end(), c) != kParts.end() ? n : 0;
    }
  }
  std::printf("identity right: %d of %d part instances (%.1f %%); all six right in %d of %d frames (%.1f %%)\n",
              right,
              all,
              all ? 100.0 * right / all : 0.0,
              t.frames_all_right,
              t.frames,
              t.frames ? 100.0 * t.frames_all_right / t.frames : 0.0);
  std::printf("tools, hands and nothing taken for a part: %d (of %d tools and hands in view)\n", tools_as_part, tools);
  std::printf(
      "parts hidden (under %.0f %% in view: under the shaft's gear or a hand, a face too dark), not scored: %d\n",
      100 * kMinVisible,
      t.hidden);
  std::printf(
      "pose error of the right ones (ADD / ADD-S): median %.2f mm, p95 %.2f mm; %d right with no pose; %d of the "
      "parts that go one way round only reported with their turn unknown (ADD-S)\n",
      Percentile(t.error_mm, 0.5),
      Percentile(t.error_mm, 0.95),
      t.no_pose,
      t.turn_unknown);
  for (const auto& [p, e] : t.error_by_part)
    std::printf(
        "  %-8s median %.2f mm, p95 %.2f mm (%zu)\n", p.c_str(), Percentile(e, 0.5), Percentile(e, 0.95), e.size());
  std::printf("time per frame: median %.0f ms (segmentation %.0f, search %.0f, decision %.1f), p95 %.0f ms\n",
              1000 * Percentile(t.frame_s, 0.5),
              1000 * Percentile(t.segment_s, 0.5),
              1000 * Percentile(t.search_s, 0.5),
              1000 * Percentile(t.decide_s, 0.5),
              1000 * Percentile(t.frame_s, 0.95));
}

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

int main(int argc, char** argv) {
  int scenes = 100;
  unsigned seed = 3;
  bool peer = false, peer_only = false, use_ppf = false, ppf_only = false;
  bench::PpfSettings ppf_settings;
  int only_scene = -1;  // --only K: the scenes before K drawn but not recognised, then K alone
  bool timing = true;
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // a line at a time: the log of a long run can be read as it goes
  std::vector<std::string> pos;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--peer") == 0)
      peer = true;
    else if (std::strcmp(argv[i], "--peer-only") == 0)
      peer = peer_only = true;
    else if (std::strcmp(argv[i], "--ppf") == 0)
      use_ppf = true;
    else if (std::strcmp(argv[i], "--ppf-only") == 0)
      use_ppf = ppf_only = true;
    else if (std::strcmp(argv[i], "--ppf-score") == 0 && i + 1 < argc)
      ppf_settings.min_score = std::atof(argv[++i]);
    else if (std::strcmp(argv[i], "--ppf-step") == 0 && i + 1 < argc)
      ppf_settings.scene_step = std::max(1, std::atoi(argv[++i]));
    else if (std::strcmp(argv[i], "--no-timing") == 0)
      timing = false;
    else if (std::strcmp(argv[i], "--only") == 0 && i + 1 < argc)
      only_scene = std::atoi(argv[++i]);
    else
      pos.emplace_back(argv[i]);
  }
  const bool run_ours = !peer_only && !ppf_only;
  if (!pos.empty()) scenes = std::max(1, std::atoi(pos[0].c_str()));
  if (pos.size() > 1) seed = static_cast<unsigned>(std::atoi(pos[1].c_str()));
  if (only_scene >= 0) scenes = only_scene + 1;
  const std::string demo = std::string(SAR_SOURCE_DIR) + "/content/demo/";
  std::filesystem::create_directories("out/recognition");

  rig::Rig rig = devices::LoadCalibratedRig("sim");
  rig.scene.hand.clear();
  const Pose away = Pose::FromEulerXyz(0, 0, 0, {3.0, 3.0, 0.0});  // off the bench, out of view
  for (rig::SimPart& p : rig.scene.parts) p.in_bin.clear(), p.workbench_from_object = away;
  auto add_part = [&](const std::string& name, const std::string& mesh, const Eigen::Vector3d& albedo) {
    rig::SimPart p;
    p.name = name, p.mesh = mesh, p.albedo = albedo, p.workbench_from_object = away;
    rig.scene.parts.push_back(p);
  };
  add_part("bolt", demo + "parts/bolt.glb", {0.72, 0.73, 0.76});
  add_part("bracket", demo + "parts/bracket.glb", {0.66, 0.68, 0.62});
  for (const std::string& t : kTools) {
    const std::string path = "out/recognition/" + t + ".glb";
    SaveGlb(path, Tool(t));
    add_part(t, path, bench::ToolAlbedo(t));
  }
  auto platform = gfx::CreatePlatform();
  sim::Simulator sim(rig, *platform);
  // The same bench seen by an ideal sensor (exact depth wherever a surface faces it no more
  // obliquely than the sensor reads, nothing lost to a dark or shiny face): what could be seen of
  // a part, against which how much of it is in view is measured.
  rig::Rig ideal_rig = rig;
  ideal_rig.depth.ApplyProfile("ideal");
  ideal_rig.depth.max_incidence_deg = rig.depth.max_incidence_deg;  // what no sensor of its kind reads
  sim::Simulator ideal(ideal_rig, *platform);

  // The parts as the runtime knows them: whole surfaces (a part may lie any way up).
  std::vector<KnownPart> known;
  std::map<std::string, std::shared_ptr<const registration::Model>> models;
  for (const std::string& name : kParts) {
    const std::string mesh = name == "housing" ? demo + "gearbox_housing.glb" : demo + "parts/" + name + ".glb";
    known.push_back(PrepareKnownPart(name, LoadMesh(mesh), "out/model_cache"));
    models[name] = known.back().model;
    std::printf("%s: %zu ISS keypoints (%zu one per voxel), turn symmetry of order %d, %zu lookalike turns\n",
                name.c_str(),
                known.back().model->keypoint_count(),
                known.back().dense->keypoint_count(),
                known.back().symmetry.order,
                known.back().symmetry.lookalike_deg.size());
    std::printf("  the recognizer's rests (down, model frame):");
    for (const Eigen::Vector3d& d : known.back().rests) std::printf(" (%.2f %.2f %.2f)", d.x(), d.y(), d.z());
    std::printf("\n");
    // How it can lie: each face it rests on, its share, and how high it then stands.
    std::vector<RestingFace> faces = RestingFaces(*models[name]);
    double total = 0;
    for (const RestingFace& f : faces) total += f.weight;
    std::printf("  rests on %zu faces:", faces.size());
    std::sort(
        faces.begin(), faces.end(), [](const RestingFace& a, const RestingFace& b) { return a.weight > b.weight; });
    for (size_t i = 0; i < std::min<size_t>(faces.size(), 6); ++i) {
      const Pose r(Eigen::Quaterniond::FromTwoVectors(faces[i].down, -Eigen::Vector3d::UnitZ()),
                   Eigen::Vector3d::Zero());
      const Eigen::AlignedBox3d b = PosedBox(*models[name], r);
      std::printf(" (%.2f %.2f %.2f) %.0f %% %.0f mm high;",
                  faces[i].down.x(),
                  faces[i].down.y(),
                  faces[i].down.z(),
                  100 * faces[i].weight / total,
                  1000 * b.sizes().z());
    }
    std::printf("\n");
  }
  registration::ModelOptions mo;
  mo.visible_only = false;
  std::map<std::string, std::shared_ptr<const registration::Model>> tool_models;
  for (const std::string& t : kTools) tool_models[t] = registration::Model::Prepare(Tool(t), 1.0, mo, "");

  BenchRecognizer recognizer(rig.depth.intrinsics, rig.depth.workbench_from_device, known);
  uint64_t frame = 0;
  double t = 0;
  auto next_frame = [&] {
    DepthFrame f = sim.RenderDepth(t, frame++);
    devices::CorrectDepth(rig, &f);
    t += 1.0 / 30;
    return f;
  };
  {
    std::vector<DepthFrame> bg;
    for (int i = 0; i < 30; ++i) bg.push_back(next_frame());
    std::vector<const DepthFrame*> ptr;
    for (const DepthFrame& f : bg) ptr.push_back(&f);
    recognizer.SetBackground(ptr);
  }
  std::unique_ptr<bench::PclRecognition> stock;
  if (peer) {
    const double t0 = Now();
    stock = std::make_unique<bench::PclRecognition>(rig.depth.intrinsics, rig.depth.workbench_from_device, known);
    std::printf("PCL stock pipeline trained in %.1f s: %s\n", Now() - t0, stock->Describe().c_str());
  }
  std::unique_ptr<bench::PpfRecognition> point_pairs;
  if (use_ppf) {
    point_pairs = std::make_unique<bench::PpfRecognition>(rig.depth.workbench_from_device, known, ppf_settings);
    std::printf(
        "PCL point-pair features trained in %.1f s: %s\n", point_pairs->train_s(), point_pairs->Describe().c_str());
  }

  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const Pose housing_fixture = Pose::FromEulerXyz(0, 0, 20 * M_PI / 180, {0.0, 0.20, 0.0});
  // A pose for a thing lying on a face its centre stands over (drawn by how often it lands on
  // it; the housing, the mug and the carton stand as modelled), turned by `yaw`, the middle of
  // its footprint at (x, y), standing on z = floor.
  std::map<const registration::Model*, std::vector<RestingFace>> resting;
  auto rest = [&](const registration::Model& m, bool upright, double yaw, double x, double y, double floor) {
    Pose r;
    if (!upright) {
      std::vector<RestingFace>& faces = resting[&m];
      if (faces.empty()) faces = RestingFaces(m);
      double total = 0;
      for (const RestingFace& f : faces) total += f.weight;
      double pick = u(rng) * total;
      Eigen::Vector3d down = -Eigen::Vector3d::UnitZ();
      for (const RestingFace& f : faces) {
        down = f.down;
        if ((pick -= f.weight) <= 0) break;
      }
      r = Pose(Eigen::Quaterniond::FromTwoVectors(down, -Eigen::Vector3d::UnitZ()), Eigen::Vector3d::Zero());
    }
    r = Pose::FromEulerXyz(0, 0, yaw, {0, 0, 0}) * r;
    const Eigen::AlignedBox3d b = PosedBox(m, r);
    return Pose(Eigen::Quaterniond::Identity(), {x - b.center().x(), y - b.center().y(), floor - b.min().z()}) * r;
  };
  const auto& bins = rig.scene.bins;
  std::vector<Placed> last_truth;
  DepthFrame last_frame;

  // One scene: `n` parts (all six: the figures; fewer: the timing), with tools and a hand or not.
  int scene_index = -1;
  auto run = [&](int n, bool clutter, Tally* ours, Tally* theirs, Tally* pairs) {
    std::vector<Placed> truth;
    for (const rig::SimPart& p : rig.scene.parts) sim.SetPartPose(p.name, away);
    std::vector<std::string> names = kParts;
    std::shuffle(names.begin(), names.end(), rng);
    names.resize(static_cast<size_t>(n));
    // The housing in the fixture, at a random pose on the bench, or absent (n < 6); a third of the
    // time with the bearing (and then half the time the shaft too) pressed onto it.
    std::vector<Placed> placed;
    auto fits = [&](const Eigen::AlignedBox3d& b) {
      if (b.min().x() < -0.33 || b.max().x() > 0.33 || b.min().y() < -0.04 || b.max().y() > 0.44) return false;
      for (const rig::SimBin& bin : bins) {
        const Eigen::Vector3d c = bin.workbench_from_bin.translation();
        Eigen::AlignedBox3d z(c - bin.size_m / 2 - Eigen::Vector3d(0.01, 0.01, 1),
                              c + bin.size_m / 2 + Eigen::Vector3d(0.01, 0.01, 1));
        if (z.intersects(b)) return false;
      }
      for (const Placed& q : placed) {
        Eigen::AlignedBox3d g = q.box;
        g.extend(g.max() + Eigen::Vector3d(0.015, 0.015, 0)), g.extend(g.min() - Eigen::Vector3d(0.015, 0.015, 0));
        if (g.intersects(b)) return false;
      }
      return true;
    };
    auto place = [&](const std::string& name, const registration::Model& m, bool is_part) {
      // Small parts go in a bin a third of the time.
      const bool small = name == "bearing" || name == "shaft" || name == "bolt";
      for (int attempt = 0; attempt < 200; ++attempt) {
        const bool upright = name == "housing" || name == "mug" || name == "carton";
        const double yaw = 2 * M_PI * u(rng);
        Pose pose;
        if (small && u(rng) < 0.33) {
          const rig::SimBin& bin = bins[static_cast<size_t>(u(rng) * bins.size()) % bins.size()];
          const Eigen::Vector3d c = bin.workbench_from_bin.translation();
          const Eigen::Vector2d in = (bin.size_m.head<2>() / 2).array() - bin.wall_m - 0.005;
          pose =
              rest(m, upright, yaw, c.x() + (2 * u(rng) - 1) * in.x(), c.y() + (2 * u(rng) - 1) * in.y(), bin.wall_m);
          const Eigen::AlignedBox3d b = PosedBox(m, pose);
          if ((b.min().head<2>() - (c.head<2>() - in)).minCoeff() < -0.004 ||
              (c.head<2>() + in - b.max().head<2>()).minCoeff() < -0.004)
            continue;
          bool clear = true;
          for (const Placed& q : placed) clear = clear && !q.box.intersects(b);
          if (!clear) continue;
          placed.push_back({name, pose, b, is_part});
          return true;
        }
        pose = rest(m, upright, yaw, -0.30 + 0.60 * u(rng), -0.02 + 0.44 * u(rng), 0);
        const Eigen::AlignedBox3d b = PosedBox(m, pose);
        if (!fits(b)) continue;
        placed.push_back({name, pose, b, is_part});
        return true;
      }
      return false;
    };
    const bool has_housing = std::find(names.begin(), names.end(), "housing") != names.end();
    bool bearing_on = false, shaft_on = false;
    if (has_housing) {
      Pose h = housing_fixture;
      if (u(rng) < 0.5)
        h = rest(*models["housing"], true, 2 * M_PI * u(rng), -0.2 + 0.4 * u(rng), 0.08 + 0.25 * u(rng), 0);
      placed.push_back({"housing", h, PosedBox(*models["housing"], h), true});
      const bool has_bearing = std::find(names.begin(), names.end(), "bearing") != names.end();
      const bool has_shaft = std::find(names.begin(), names.end(), "shaft") != names.end();
      bearing_on = has_bearing && u(rng) < 0.33;
      shaft_on = bearing_on && has_shaft && u(rng) < 0.5;
      if (bearing_on) placed.push_back({"bearing", h, PosedBox(*models["bearing"], h), true});
      if (shaft_on) placed.push_back({"shaft", h, PosedBox(*models["shaft"], h), true});
    }
    for (const std::string& name : names) {
      if (name == "housing" || (name == "bearing" && bearing_on) || (name == "shaft" && shaft_on)) continue;
      place(name, *models[name], true);
    }
    if (clutter) {
      std::vector<std::string> tools = kTools;
      std::shuffle(tools.begin(), tools.end(), rng);
      for (int i = 0; i < 2; ++i)
        place(tools[static_cast<size_t>(i)], *tool_models[tools[static_cast<size_t>(i)]], false);
    }
    for (const Placed& p : placed) sim.SetPartPose(p.name, p.pose);
    truth = placed;
    std::vector<rig::HandKeyframe> hand;
    if (clutter && u(rng) < 0.5) {
      // Over a part: 2-6 cm above its top.
      const Placed& p = placed[static_cast<size_t>(u(rng) * placed.size()) % placed.size()];
      const Eigen::Vector3d tip(p.box.center().x(), p.box.center().y(), p.box.max().z() + 0.02 + 0.04 * u(rng));
      hand.push_back({0, tip});
      Placed h;
      h.name = "hand";
      // The finger, up from the tip and towards the operator (-y), tilted 45 degrees.
      h.box.extend(tip - Eigen::Vector3d(0.015, 0.08, 0.015));
      h.box.extend(tip + Eigen::Vector3d(0.015, 0.015, 0.08));
      truth.push_back(h);
    }
    sim.SetHand(hand);
    // Half a second of the still bench, pooled.
    const auto first_t = t;
    const auto first_frame = frame;
    std::vector<DepthFrame> still;
    for (int i = 0; i < kPooled; ++i) still.push_back(next_frame());
    std::vector<const DepthFrame*> ptr;
    for (const DepthFrame& x : still) ptr.push_back(&x);
    // How much of each part is in view: what the sensor sees of it in the scene against what an
    // ideal sensor would see of it alone on the bench (in the first of the still frames).
    {
      const DepthFrame& in_scene = still.front();
      for (Placed& p : truth) {
        if (!p.part) continue;
        ideal.SetPartPose(p.name, p.pose);
        const DepthFrame alone = ideal.RenderDepth(first_t, first_frame);
        ideal.SetPartPose(p.name, away);
        const registration::Model& m = *models.at(p.name);
        p.visible = SeenPoints(m, p.pose, rig, in_scene) / std::max(1.0, 1.0 * SeenPoints(m, p.pose, rig, alone));
      }
    }
    const DepthFrame f = StillDepth(ptr);
    last_truth = truth;
    last_frame = f;
    if (only_scene >= 0 && scene_index != only_scene) return BenchRecognition{};
    double t0 = Now();
    BenchRecognition r;
    if (run_ours) {
      r = recognizer.Recognize(f, kPooled);
      ours->frame_s.push_back(Now() - t0);
      ours->segment_s.push_back(r.segment_s);
      ours->search_s.push_back(r.search_s);
      ours->decide_s.push_back(r.decide_s);
      std::vector<Eigen::Vector3f> fg;
      if (std::getenv("SAR_RECOGNITION_VERBOSE")) fg = recognizer.Foreground(f, kPooled);
      Score(r.objects, truth, models, ours, fg.empty() ? nullptr : &fg);
    }
    // A peer on the same frame, timed and scored as ours.
    auto peer_frame = [&](const auto& other, Tally* tally) {
      const double p0 = Now();
      BenchRecognition s = other.Recognize(f, kPooled, recognizer);
      tally->frame_s.push_back(Now() - p0);
      tally->segment_s.push_back(s.segment_s);
      tally->search_s.push_back(s.search_s);
      tally->decide_s.push_back(s.decide_s);
      Score(s.objects, truth, models, tally);
      return s;
    };
    if (stock && theirs) peer_frame(*stock, theirs);
    if (point_pairs && pairs) {
      BenchRecognition s = peer_frame(*point_pairs, pairs);
      if (ppf_only && std::getenv("SAR_RECOGNITION_VERBOSE")) r = std::move(s);
    }
    return r;
  };

  Tally ours, theirs, pairs;
  for (int s = 0; s < scenes; ++s) {
    scene_index = s;
    const BenchRecognition r = run(6, true, &ours, &theirs, &pairs);
    if (std::getenv("SAR_RECOGNITION_VERBOSE")) {
      for (const Placed& p : last_truth) {
        const Eigen::Vector3d c = p.box.center() * 1000;
        std::printf("  scene %d truth %-11s at %4.0f %4.0f %4.0f\n", s, p.name.c_str(), c.x(), c.y(), c.z());
      }
      for (const RecognizedObject& o : r.objects) {
        const Eigen::Vector3d c = o.box.center() * 1000;
        std::printf(
            "  scene %d: at %4.0f %4.0f %4.0f %s: %s\n", s, c.x(), c.y(), c.z(), ToString(o.kind), o.reason.c_str());
      }
      // The foreground seen from above, 1 px a millimetre, brighter higher.
      Image img;
      img.width = 1100, img.height = 600;
      img.rgba.assign(static_cast<size_t>(img.width) * img.height * 4, 0);
      for (const Eigen::Vector3f& q : recognizer.Foreground(last_frame, kPooled)) {
        const int x = static_cast<int>((q.x() + 0.55) * 1000), y = static_cast<int>((0.5 - q.y()) * 1000);
        if (x < 0 || y < 0 || x >= img.width || y >= img.height) continue;
        const uint8_t v = static_cast<uint8_t>(std::clamp(60 + q.z() * 1500, 0.0f, 255.0f));
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int xx = std::clamp(x + dx, 0, img.width - 1), yy = std::clamp(y + dy, 0, img.height - 1);
            uint8_t* px = &img.rgba[(static_cast<size_t>(yy) * img.width + xx) * 4];
            px[0] = px[1] = px[2] = v, px[3] = 255;
          }
      }
      SavePng("out/recognition/scene_" + std::to_string(s) + ".png", img);
    }
    if ((s + 1) % 10 == 0) std::fprintf(stderr, "%d of %d scenes\n", s + 1, scenes);
  }
  if (run_ours) Print("ours (tracking::BenchRecognizer)", ours);
  if (stock) Print(("PCL stock (" + stock->Describe() + ")").c_str(), theirs);
  if (point_pairs) Print(("PCL PPF (" + point_pairs->Describe() + ")").c_str(), pairs);
  if (only_scene >= 0 || !timing) return 0;

  // How the time grows with the parts: 1, 3 and 6, no tools or hand.
  std::printf("\ntime per frame by parts on the bench (no tools, no hand; median of 10 scenes):\n");
  for (int n : {1, 3, 6}) {
    Tally a, b, c;
    for (int s = 0; s < 10; ++s) run(n, false, &a, &b, &c);
    std::printf("  %d part%s:", n, n == 1 ? " " : "s");
    if (run_ours)
      std::printf(" ours %.0f ms (segmentation %.0f, search %.0f, decision %.1f)",
                  1000 * Percentile(a.frame_s, 0.5),
                  1000 * Percentile(a.segment_s, 0.5),
                  1000 * Percentile(a.search_s, 0.5),
                  1000 * Percentile(a.decide_s, 0.5));
    if (stock)
      std::printf("%s PCL stock %.0f ms (segmentation %.0f, search %.0f, decision %.1f)",
                  run_ours ? ";" : "",
                  1000 * Percentile(b.frame_s, 0.5),
                  1000 * Percentile(b.segment_s, 0.5),
                  1000 * Percentile(b.search_s, 0.5),
                  1000 * Percentile(b.decide_s, 0.5));
    if (point_pairs)
      std::printf("%s PCL PPF %.0f ms (segmentation %.0f, search %.0f)",
                  run_ours || stock ? ";" : "",
                  1000 * Percentile(c.frame_s, 0.5),
                  1000 * Percentile(c.segment_s, 0.5),
                  1000 * Percentile(c.search_s, 0.5));
    std::printf("\n");
  }
  std::printf("sensor: a frame every %.0f ms at %d fps (the latency before a frame arrives is the device's)\n",
              1000.0 / rig.depth.fps,
              static_cast<int>(rig.depth.fps));
  return 0;
}
