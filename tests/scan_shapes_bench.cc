// Scans of shapes the scanner was not tuned on (issue #13): each shape, scaled to 12 cm, scanned
// on the simulated turntable (121 frames, the structured-light twin, frames corrected by its
// calibration as `sar scan` does), meshed both ways: carved by the free space the views saw (the
// default) and PCL's Poisson with the base closed (`--poisson`, as before issue #13). Against the
// true mesh (the twin's poses place it; no alignment):
//   accuracy      the delivered mesh's seen vertices to the truth (carved), and the whole mesh's
//                 surface to the truth (both);
//   completeness  the true outer surface (what a view from outside sees: OuterSamples) within 2 mm
//                 of the mesh; its underside stands on the turntable, so one pass cannot see it;
//   seen through  vertices where two frames read 5 mm past them at their pixel and each of its
//                 24 neighbours (true poses): surface invented in space a view saw empty;
//   the report    the stated frame's own error, and the shape's by the twin's poses against what
//                 an independent alignment (PCL's ICP) leaves (lines `<shape>: the report, ...`).
// Prints a table and writes each shape's GLB, the two meshes and pictures of the carved ones
// (one pass, two passes) coloured by what was seen, from above and from below (`_below`).
// Usage: scan_shapes_bench [frames per turn, default 120] [work folder, default out/scan_shapes] [shape]
// With SAR_SCAN_BENCH_FRAMES set, every sixth frame's pose error is printed: its turn about the
// vertical, its tilt, and its offset at the part's centre (part frame).
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "sar/assets/mesh.h"
#include "sar/assets/primitives.h"
#include "sar/camera/gl_projection.h"
#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/recon/outline.h"
#include "sar/recon/scan_eval.h"
#include "sar/recon/scanner.h"
#include "sar/scene/picture.h"
#include "sar/sim/scan_path.h"

using namespace sar;

namespace {

struct Shape {
  std::string name, kind, path;
  float turn_x_deg = 0;  // stood on another face first
};

// One primitive, scaled so its largest side is `size`, standing on z = 0 centred over the origin.
Mesh Prepared(const Mesh& in, float size, float turn_x_deg) {
  MeshPrimitive m;
  const Eigen::Matrix3f r =
      Eigen::AngleAxisf(turn_x_deg * static_cast<float>(M_PI) / 180, Eigen::Vector3f::UnitX()).toRotationMatrix();
  for (const MeshPrimitive& p : in.primitives) {
    const auto base = static_cast<uint32_t>(m.positions.size());
    for (const auto& v : p.positions) m.positions.push_back(r * v);
    for (uint32_t i : p.indices) m.indices.push_back(base + i);
  }
  Eigen::AlignedBox3f box;
  for (const auto& v : m.positions) box.extend(v);
  const float scale = size / box.sizes().maxCoeff();
  const Eigen::Vector3f shift(-box.center().x(), -box.center().y(), -box.min().z());
  for (auto& v : m.positions) v = (v + shift) * scale;
  ComputeVertexNormals(m);
  Mesh out = MakeMesh({m}, Eigen::Vector4f(0.65f, 0.6f, 0.55f, 1));
  return out;
}

// PictureView's, from the other side and below: the underside, which one pass guesses.
View ViewFromBelow(const Eigen::AlignedBox3f& b) {
  View view = PictureView(b);
  const Eigen::Vector3d centre = b.center().cast<double>();
  const double distance = 1.1 * b.sizes().norm() * 1.6 + 0.05;
  const Eigen::Vector3d eye = centre + distance * Eigen::Vector3d(-0.55, 0.75, -0.62).normalized();
  view.camera_from_workbench = LookAt(eye, centre, {0, 0, 1}).Inverse();
  return view;
}

// A tray 12 x 8 x 5 cm, its floor and walls 2.5 mm thick, open at the top.
Mesh Tray() { return MakeTray({0.12f, 0.08f, 0.05f}, 0.0025f); }

struct Figures {
  double seen_mean = 0, seen_p95 = 0, mean = 0, p95 = 0, complete = 0, seen_share = 0;
  size_t through = 0, vertices = 0;
  double worst_frame_mm = 0;  // a registered frame's pose error at the part (truth by frame 0)
  int bad_frames = 0;         // frames more than 3 mm off
  bool watertight = false;
  double mesh_s = 0;
  std::vector<Eigen::Vector3f> missed;          // the true outer surface more than 2 mm from the mesh (part frame)
  Mesh placed;                                  // the mesh in the part's frame
  std::vector<Eigen::Vector3f> through_points;  // the vertices where a view saw through (part frame)
  size_t through_seen = 0;                      //   of them, flagged seen
  size_t through_own = 0;  // the same count at the scan's own poses (the poses its free space was carved by)
  std::vector<size_t> missed_by_distance;  // of `missed`: 2-3 mm from the mesh, 3-5, 5-10, further
  std::vector<size_t> missed_index;        // of `missed`: each one's index in the outer samples
};

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 120;
  const std::string work = argc > 2 ? argv[2] : "out/scan_shapes";
  const std::string only = argc > 3 ? argv[3] : "";  // one shape by name
  std::filesystem::create_directories(work);
  const std::vector<Shape> shapes = {
      {"bunny",
       "organic, on its side as the file has it: overhangs",
       "/usr/share/doc/opencv-doc/examples/viz/data/bunny.ply"},
      {"sh2", "mechanical, concave pockets", "/usr/share/opencascade/data/stl/sh2.stl"},
      {"tray", "thin-walled (2.5 mm walls, open at the top)", ""},
      {"bearing", "a through-hole", "/usr/share/opencascade/data/stl/bearing.stl"},
      {"motor", "an assembly of 13 solids", "/usr/share/opencascade/data/stl/motor.stl"},
      {"housing", "the demo housing, for reference", SAR_SOURCE_DIR "/content/demo/gearbox_housing.glb"},
  };
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  std::printf(
      "| shape | | mesh to truth, mean / p95 | seen vertices to truth, mean / p95 | true outer surface within 2 mm | "
      "vertices where a view saw through | watertight | meshing |\n|---|---|---|---|---|---|---|---|\n");
  for (const Shape& shape : shapes) {
    if (!only.empty() && shape.name != only) continue;
    if (!shape.path.empty() && !std::filesystem::exists(shape.path)) {
      std::printf("| %s | missing: %s (./setup.sh) | | | | | | |\n", shape.name.c_str(), shape.path.c_str());
      continue;
    }
    const Mesh truth = Prepared(shape.path.empty() ? Tray() : LoadMesh(shape.path), 0.12f, shape.turn_x_deg);
    const std::string glb = work + "/" + shape.name + ".glb";
    SaveGlb(glb, truth);
    rig::Rig rig = devices::LoadCalibratedRig("sim");
    rig.scene.hand.clear();
    rig.scene.parts.clear();
    rig::SimPart part;
    part.name = "part", part.mesh = glb, part.albedo = {0.65, 0.6, 0.55};
    rig.scene.parts.push_back(part);
    sim::Simulator sim(rig, *platform);
    sim::ScanPath path;
    path.part = "part";
    path.frames = frames;
    recon::ScanOptions poisson_options;
    poisson_options.poisson = true;
    recon::Scanner carved(rig.depth.intrinsics, recon::ScanOptions()), poisson(rig.depth.intrinsics, poisson_options),
        two(rig.depth.intrinsics, recon::ScanOptions());
    const auto corrected = [&](DepthFrame f) {
      devices::CorrectDepth(rig, &f);
      return f;
    };
    for (int k = 0; k < 3; ++k) {
      const DepthFrame empty = corrected(sim::CaptureEmptyScene(sim, path, k));
      carved.AddBackground(empty), poisson.AddBackground(empty), two.AddBackground(empty);
    }
    std::vector<Pose> part_from_depth;
    std::vector<std::vector<uint16_t>> depth;
    for (int k = 0; k <= frames; ++k) {
      const sim::ScanCapture c = sim::CaptureScan(sim, path, k, false);
      const DepthFrame f = corrected(c.depth);
      part_from_depth.push_back(c.workbench_from_part.Inverse() * c.workbench_from_depth);
      depth.push_back(f.depth_mm);
      if (!carved.lost()) carved.Add(f);
      if (!poisson.lost()) poisson.Add(f);
      if (!two.lost()) two.Add(f);
    }
    // The second pass: the part turned over, once more round.
    const size_t first_pass = depth.size();
    std::string turn;
    // The scanner says how to lay the part for the second pass (what pass 1 guessed, most of it in
    // view); the twin's operator lays the true part so (the rest of its own nearest the asked).
    const recon::RestSuggestion asked = two.SuggestRest();
    if (asked.ok) {
      size_t first_seen = 0;
      while (first_seen < two.frames().size() && !two.frames()[first_seen].registered) ++first_seen;
      const Pose part_from_object = part_from_depth[first_seen] * two.frames()[first_seen].object_from_depth.Inverse();
      path.rest = sim::LaidAsAsked(truth, part_from_object.rotation() * asked.down, &turn);
      turn = asked.words + "; the twin laid it " + turn;
      std::printf("%s: rests weighed (down in pass 1's frame, share of drops, of its guess in view):",
                  shape.name.c_str());
      for (const auto& c : asked.candidates)
        std::printf(" (%.2f %.2f %.2f) %.0f %% %.0f %%;",
                    c.down.x(),
                    c.down.y(),
                    c.down.z(),
                    100 * c.share,
                    100 * c.guessed_shown);
      std::printf("\n");
      SaveMeshPicture(renderer,
                      asked.laid,
                      gfx::Shading::kLit,
                      Eigen::Vector4f::Ones(),
                      PictureView(asked.laid.Bounds()),
                      work + "/" + shape.name + "_next_rest.png");
    } else {
      path.rest = sim::TurnedOver(truth, &turn);
      std::printf("%s: no rest suggested (%s); the twin turns it over\n", shape.name.c_str(), asked.reason.c_str());
    }
    two.NextPass();
    for (int k = frames + 1; k <= 2 * frames + 1; ++k) {
      const sim::ScanCapture c = sim::CaptureScan(sim, path, k, false);
      const DepthFrame f = corrected(c.depth);
      part_from_depth.push_back(c.workbench_from_part.Inverse() * c.workbench_from_depth);
      depth.push_back(f.depth_mm);
      if (!two.lost()) two.Add(f);
    }
    std::vector<Eigen::Vector3f> ts, tn;
    recon::SampleSurface(truth, 0.001, &ts, &tn);
    std::vector<uint8_t> is_outer;
    const std::vector<Eigen::Vector3f> outer = recon::OuterSamples(truth, ts, tn, &is_outer);
    {  // which of the truth's samples count as its outer surface, and which not (part frame)
      Mesh kept, left;
      kept.primitives.emplace_back().positions = outer;
      auto& rest = left.primitives.emplace_back().positions;
      for (size_t i = 0; i < ts.size(); ++i)
        if (!is_outer[i]) rest.push_back(ts[i]);
      SavePly(work + "/" + shape.name + "_outer.ply", kept);
      SavePly(work + "/" + shape.name + "_inner.ply", left);
    }
    const PinholeCamera& dk = rig.depth.intrinsics;
    // `views`: the frames the scan was given (the seen-through check uses theirs alone).
    // A mesh in the scan's frame (`r`'s) against the truth.
    auto measure_mesh = [&](const recon::ScanResult& r, const Mesh& mesh, size_t views, Figures* out) {
      const Pose part_from_object = part_from_depth[0] * r.frames[0].object_from_depth.Inverse();
      // Each registered frame's pose against the truth (by frame 0): the sensor's offset at the part.
      for (size_t k = 0; k < r.frames.size() && k < part_from_depth.size(); ++k) {
        if (!r.frames[k].registered) continue;
        const Pose error = part_from_depth[k].Inverse() * part_from_object * r.frames[k].object_from_depth;
        const double mm = 1000 * (error * Eigen::Vector3d(0, 0, 0.55) - Eigen::Vector3d(0, 0, 0.55)).norm();
        out->worst_frame_mm = std::max(out->worst_frame_mm, mm);
        if (mm > 3) ++out->bad_frames;
        if (std::getenv("SAR_SCAN_BENCH_FRAMES") && &mesh == &r.mesh && k % 6 == 0) {
          const Pose e = part_from_object * r.frames[k].object_from_depth * part_from_depth[k].Inverse();
          const Eigen::Matrix3d m = e.RotationMatrix();
          const Eigen::Vector3d c = truth.Bounds().center().cast<double>();
          const Eigen::Vector3d d = 1000 * (e * c - c);
          std::printf(
              "frame %3zu: %.2f mm at the part; yaw %.3f deg tilt %.3f deg; at the centre x %.2f y %.2f z %.2f mm\n",
              k,
              mm,
              std::atan2(m(1, 0), m(0, 0)) * 180 / M_PI,
              std::acos(std::clamp(m(2, 2), -1.0, 1.0)) * 180 / M_PI,
              d.x(),
              d.y(),
              d.z());
        }
      }
      Mesh placed = mesh;
      for (auto& p : placed.primitives[0].positions) p = (part_from_object * p.cast<double>()).cast<float>();
      std::vector<Eigen::Vector3f> rs, rn;
      recon::SampleSurface(placed, 0.001, &rs, &rn);
      const std::vector<double> d = recon::DistancesToMesh(rs, truth);
      out->mean = Mean(d), out->p95 = Percentile(d, 0.95);
      const std::vector<double> back = recon::DistancesToMesh(outer, placed);
      out->missed.clear();
      out->missed_index.clear();
      out->placed = placed;
      out->missed_by_distance.assign(4, 0);
      for (size_t i = 0; i < back.size(); ++i) {
        if (back[i] <= 0.002) continue;
        out->missed.push_back(outer[i]);
        out->missed_index.push_back(i);
        ++out->missed_by_distance[back[i] < 0.003 ? 0 : back[i] < 0.005 ? 1 : back[i] < 0.01 ? 2 : 3];
      }
      out->complete =
          static_cast<double>(std::count_if(back.begin(), back.end(), [](double x) { return x <= 0.002; })) /
          static_cast<double>(back.size());
      const auto& positions = placed.primitives[0].positions;
      out->vertices = positions.size();
      std::vector<Eigen::Vector3f> seen;
      if (&mesh == &r.mesh) {  // the seen flags are the scan's mesh's
        for (size_t i = 0; i < r.seen.size(); ++i) {
          if (r.seen[i]) seen.push_back(positions[i]);
        }
      }
      if (!seen.empty()) {
        const std::vector<double> ds = recon::DistancesToMesh(seen, truth);
        out->seen_mean = Mean(ds), out->seen_p95 = Percentile(ds, 0.95);
        out->seen_share = static_cast<double>(seen.size()) / static_cast<double>(positions.size());
      }
      const std::vector<Pose> pose_views(part_from_depth.begin(), part_from_depth.begin() + views);
      const std::vector<std::vector<uint16_t>> depth_views(depth.begin(), depth.begin() + views);
      std::vector<uint8_t> through_flags;
      out->through = recon::CountSeenThrough(positions, pose_views, depth_views, dk, 2, 0.005, 2, &through_flags);
      out->through_points.clear();
      out->through_seen = 0;
      for (size_t i = 0; i < through_flags.size(); ++i) {
        if (!through_flags[i]) continue;
        out->through_points.push_back(positions[i]);
        if (&mesh == &r.mesh && i < r.seen.size()) out->through_seen += r.seen[i];
      }
      std::vector<Pose> own_poses;
      std::vector<std::vector<uint16_t>> own_depth;
      for (size_t k = 0; k < views && k < r.frames.size(); ++k) {
        if (!r.frames[k].registered) continue;
        own_poses.push_back(r.frames[k].object_from_depth);
        own_depth.push_back(depth[k]);
      }
      out->through_own =
          recon::CountSeenThrough(mesh.primitives[0].positions, own_poses, own_depth, dk, 2, 0.005, 2, nullptr);
    };
    auto measure = [&](recon::Scanner& scanner, size_t views, Figures* out, recon::ScanResult* kept) {
      *kept = scanner.Finish();
      out->mesh_s = kept->mesh_s;
      if (kept->mesh.primitives.empty()) return false;
      measure_mesh(*kept, kept->mesh, views, out);
      out->watertight = kept->watertight;
      return true;
    };
    Figures fc, fp, f2;
    recon::ScanResult rc, rp, r2;
    const bool ok_c = measure(carved, first_pass, &fc, &rc), ok_p = measure(poisson, first_pass, &fp, &rp);
    const bool ok_2 = measure(two, depth.size(), &f2, &r2);
    if (ok_2) {  // what two passes leave unseen, for a look (part frame, as <shape>.glb)
      Mesh missed;
      missed.primitives.emplace_back().positions = f2.missed;
      SavePly(work + "/" + shape.name + "_two_missed.ply", missed);
      SavePly(work + "/" + shape.name + "_two_placed.ply", f2.placed);
      Mesh seen_placed;
      auto& sp = seen_placed.primitives.emplace_back().positions;
      for (size_t i = 0; i < r2.seen.size() && i < f2.placed.primitives[0].positions.size(); ++i)
        if (r2.seen[i]) sp.push_back(f2.placed.primitives[0].positions[i]);
      SavePly(work + "/" + shape.name + "_two_placed_seen.ply", seen_placed);
    }
    // The peer: Open3D's screened Poisson on the same fused points (the one-pass carved scan's
    // surface, in its frame), trimmed where its density is low, as Open3D's documentation does.
    Figures fo;
    bool ok_o = false;
    if (ok_c) {
      Mesh points;
      MeshPrimitive p;
      p.positions = rc.surface.points;
      p.normals = rc.surface.normals;
      points.primitives.push_back(p);
      const std::string stem = work + "/" + shape.name + "_open3d";
      SavePly(stem + "_points.ply", points);
      const std::string cmd = "/usr/bin/python3 " SAR_SOURCE_DIR "/tests/scan_shapes_open3d.py " + stem +
                              "_points.ply " + stem + ".ply > " + stem + ".txt 2> " + stem + ".log";
      if (std::system(cmd.c_str()) == 0) {
        std::map<std::string, std::string> o3d;
        std::ifstream in(stem + ".txt");
        for (std::string k, v; in >> k >> v;) o3d[k] = v;
        measure_mesh(rc, LoadMesh(stem + ".ply"), first_pass, &fo);
        fo.mesh_s = std::atof(o3d["poisson_s"].c_str()) + std::atof(o3d["trim_s"].c_str());
        fo.watertight = o3d["watertight"] == "1";
        ok_o = true;
      } else {
        std::printf("scan_shapes_bench: Open3D failed (./setup.sh installs python3-open3d); see %s.log\n",
                    stem.c_str());
      }
    }
    // The carved meshes coloured by what was seen (guessed: magenta).
    auto save_seen = [&](const recon::ScanResult& r, const std::string& stem) {
      SaveGlb(work + "/" + shape.name + stem + ".glb", r.mesh);
      Mesh marked = r.mesh;
      MeshPrimitive& p = marked.primitives[0];
      p.colors.assign(p.positions.size(), Eigen::Vector4f(0.75f, 0.75f, 0.75f, 1));
      for (size_t i = 0; i < p.colors.size(); ++i) {
        if (!r.seen[i]) p.colors[i] = Eigen::Vector4f(0.9f, 0.1f, 0.8f, 1);
      }
      SaveMeshPicture(renderer,
                      marked,
                      gfx::Shading::kLit,
                      Eigen::Vector4f::Ones(),
                      PictureView(marked.Bounds()),
                      work + "/" + shape.name + stem + "_seen.png");
      SaveMeshPicture(renderer,
                      marked,
                      gfx::Shading::kLit,
                      Eigen::Vector4f::Ones(),
                      ViewFromBelow(marked.Bounds()),
                      work + "/" + shape.name + stem + "_seen_below.png");
    };
    SaveMeshPicture(renderer,
                    truth,
                    gfx::Shading::kLit,
                    Eigen::Vector4f::Ones(),
                    PictureView(truth.Bounds()),
                    work + "/" + shape.name + "_truth.png");
    SaveMeshPicture(renderer,
                    truth,
                    gfx::Shading::kLit,
                    Eigen::Vector4f::Ones(),
                    ViewFromBelow(truth.Bounds()),
                    work + "/" + shape.name + "_truth_below.png");
    if (ok_c) save_seen(rc, "_carved");
    if (ok_2) save_seen(r2, "_two");
    if (ok_p) {
      SaveGlb(work + "/" + shape.name + "_poisson.glb", rp.mesh);
      SaveMeshPicture(renderer,
                      rp.mesh,
                      gfx::Shading::kLit,
                      Eigen::Vector4f::Ones(),
                      PictureView(rp.mesh.Bounds()),
                      work + "/" + shape.name + "_poisson.png");
    }
    auto frames_line = [](const recon::ScanResult& r, const Figures& f) {
      int registered = 0;
      for (const auto& fr : r.frames) registered += fr.registered;
      char line[400];
      std::snprintf(line,
                    sizeof line,
                    "%d of %zu frames registered, the worst %.1f mm off at the part, %d over 3 mm%s%s",
                    registered,
                    r.frames.size(),
                    f.worst_frame_mm,
                    f.bad_frames,
                    r.complete ? "" : "; INCOMPLETE: ",
                    r.complete ? "" : r.reason.c_str());
      return std::string(line);
    };
    std::printf(
        "| %s | %s; one pass: %s | | | | | | |\n", shape.name.c_str(), shape.kind.c_str(), frames_line(rc, fc).c_str());
    std::string join = "not joined";
    if (!r2.joins.empty() && r2.joins[0].joined) {
      char buf[120];
      std::snprintf(buf, sizeof buf, "joined, %.0f %% overlap", 100 * r2.joins[0].overlap);
      join = buf;
    }
    std::printf(
        "| | two passes (turned %s; %s): %s | | | | | | |\n", turn.c_str(), join.c_str(), frames_line(r2, f2).c_str());
    auto row = [](const char* label, const Figures& f, bool seen) {
      char seen_col[120] = "";
      if (seen) {
        std::snprintf(seen_col,
                      sizeof seen_col,
                      "%.2f / %.2f mm (%.0f %% of its vertices)",
                      1000 * f.seen_mean,
                      1000 * f.seen_p95,
                      100 * f.seen_share);
      }
      std::printf("| | %s | %.2f / %.2f mm | %s | %.1f %% | %zu of %zu | %s | %.2f s |\n",
                  label,
                  1000 * f.mean,
                  1000 * f.p95,
                  seen_col,
                  100 * f.complete,
                  f.through,
                  f.vertices,
                  f.watertight ? "yes" : "NO",
                  f.mesh_s);
    };
    row("carved, one pass", fc, true);
    row("Poisson, one pass", fp, false);
    if (ok_o) row("Open3D Poisson, density-trimmed, one pass", fo, false);
    row("carved, two passes", f2, true);
    for (const auto& [label, f] : {std::pair<const char*, const Figures*>{"one", &fc}, {"two", &f2}}) {
      if (f->through_points.empty()) continue;
      double low = 1, high = -1;
      for (const auto& q : f->through_points) low = std::min<double>(low, q.z()), high = std::max<double>(high, q.z());
      std::printf(
          "%s: %s pass(es): %zu vertices where two views saw through, %zu of them flagged seen, %.1f-%.1f mm "
          "above the bench; at the scan's own poses %zu\n",
          shape.name.c_str(),
          label,
          f->through_points.size(),
          f->through_seen,
          1000 * low,
          1000 * high,
          f->through_own);
      Mesh marked;
      marked.primitives.emplace_back().positions = f->through_points;
      SavePly(work + "/" + shape.name + "_" + label + "_through.ply", marked);
    }
    if (ok_2) {
      // Whether the sensor read a sample at all: some frame's corrected reading at its pixel or one
      // of the 8 round it lies within 2 mm of it along the ray (the twin's poses). What no frame
      // read, a mesh can only cover by its guess.
      std::vector<Pose> depth_from_part(part_from_depth.size());
      for (size_t k = 0; k < part_from_depth.size(); ++k) depth_from_part[k] = part_from_depth[k].Inverse();
      const auto frames_reading = [&](const Eigen::Vector3f& p) {
        int n = 0;
        for (size_t k = 0; k < depth.size(); ++k) {
          const Eigen::Vector3d q = depth_from_part[k] * p.cast<double>();
          if (q.z() <= 0) continue;
          const Eigen::Vector2d px = dk.Project(q);
          const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
          bool hit = false;
          for (int dv = -1; dv <= 1; ++dv)
            for (int du = -1; du <= 1; ++du) {
              if (u + du < 0 || v + dv < 0 || u + du >= dk.width || v + dv >= dk.height) continue;
              const uint16_t mm = depth[k][static_cast<size_t>(v + dv) * dk.width + u + du];
              hit = hit || (mm > 0 && std::abs(mm * 0.001 - q.z()) < 0.002);
            }
          n += hit;
        }
        return n;
      };
      // One pass over the outer samples; the missed ones are a subset of them.
      std::vector<int> reading(outer.size());
      size_t outer_read = 0;
      Mesh unread;
      auto& unread_points = unread.primitives.emplace_back().positions;
      for (size_t i = 0; i < outer.size(); ++i) {
        reading[i] = frames_reading(outer[i]);
        outer_read += reading[i] > 0;
        if (reading[i] == 0) unread_points.push_back(outer[i]);
      }
      SavePly(work + "/" + shape.name + "_two_unread.ply", unread);
      size_t missed_read = 0, missed_read_3 = 0;
      Mesh read_missed;
      auto& read_points = read_missed.primitives.emplace_back().positions;
      for (const size_t i : f2.missed_index) {
        missed_read += reading[i] > 0, missed_read_3 += reading[i] >= 3;
        if (reading[i] > 0) read_points.push_back(outer[i]);
      }
      SavePly(work + "/" + shape.name + "_two_missed_read.ply", read_missed);
      std::printf(
          "%s: of the outer samples the sensor read %zu (%.1f %%) in some frame within 2 mm; of the missed %zu "
          "(%zu in 3 frames or more)\n",
          shape.name.c_str(),
          outer_read,
          100.0 * outer_read / outer.size(),
          missed_read,
          missed_read_3);
      const std::vector<size_t>& m = f2.missed_by_distance;
      std::printf(
          "%s: two passes miss %zu of %zu outer samples: %zu 2-3 mm from the mesh, %zu 3-5 mm, %zu 5-10 mm, %zu "
          "further\n",
          shape.name.c_str(),
          f2.missed.size(),
          outer.size(),
          m[0],
          m[1],
          m[2],
          m[3]);
    }
    // The report's two figures (issue #13): the stated frame's own error (the same rule run on the
    // true part, placed in the scan's frame by the twin's poses), and the shape's error (the truth
    // so placed), which must agree with what an independent rigid alignment leaves: PCL's ICP,
    // point to point, 5 mm, 50 iterations, of the mesh's seen vertices onto the truth's samples
    // (what the sensor read; the guess has no true surface under it to align to).
    auto report = [&](const recon::ScanResult& r, const char* label) {
      const Pose part_from_object = part_from_depth[0] * r.frames[0].object_from_depth.Inverse();
      MeshPrimitive truth_in_object;
      for (const MeshPrimitive& p : truth.primitives) {
        const auto base = static_cast<uint32_t>(truth_in_object.positions.size());
        for (const auto& v : p.positions)
          truth_in_object.positions.push_back((part_from_object.Inverse() * v.cast<double>()).cast<float>());
        for (uint32_t i : p.indices) truth_in_object.indices.push_back(base + i);
      }
      const recon::StatedFrame true_frame = recon::FindStatedFrame(truth_in_object);
      Mesh placed = r.mesh;
      for (auto& p : placed.primitives[0].positions) p = (part_from_object * p.cast<double>()).cast<float>();
      std::vector<Eigen::Vector3f> rs, rn, seen;
      recon::SampleSurface(placed, 0.001, &rs, &rn);
      for (size_t i = 0; i < r.seen.size(); ++i)
        if (r.seen[i]) seen.push_back(placed.primitives[0].positions[i]);
      pcl::PointCloud<pcl::PointXYZ>::Ptr source(new pcl::PointCloud<pcl::PointXYZ>),
          target(new pcl::PointCloud<pcl::PointXYZ>);
      for (const auto& p : seen.empty() ? rs : seen) source->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
      for (const auto& p : ts) target->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
      pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
      icp.setInputSource(source);
      icp.setInputTarget(target);
      icp.setMaxCorrespondenceDistance(0.005);
      icp.setMaximumIterations(50);
      icp.setTransformationEpsilon(1e-10);
      pcl::PointCloud<pcl::PointXYZ> aligned;
      icp.align(aligned);
      const Eigen::Matrix4f t = icp.getFinalTransformation();
      const Eigen::Matrix3f rot = t.block<3, 3>(0, 0);
      const Eigen::Vector3f shift = t.block<3, 1>(0, 3);
      std::vector<Eigen::Vector3f> rs_aligned, seen_aligned;
      for (const auto& p : rs) rs_aligned.push_back(rot * p + shift);
      for (const auto& p : seen) seen_aligned.push_back(rot * p + shift);
      const double whole = Mean(recon::DistancesToMesh(rs, truth)),
                   whole_icp = Mean(recon::DistancesToMesh(rs_aligned, truth));
      const double seen_mm = seen.empty() ? 0 : Mean(recon::DistancesToMesh(seen, truth)),
                   seen_icp = seen.empty() ? 0 : Mean(recon::DistancesToMesh(seen_aligned, truth));
      std::printf(
          "%s: the report, %s: the stated frame's own error %.2f mm, %.2f deg%s%s; the shape (truth by the twin's "
          "poses) against PCL's ICP: whole mesh mean %.3f against %.3f mm, seen vertices %.3f against %.3f mm "
          "(ICP moved it %.2f mm, %.2f deg)\n",
          shape.name.c_str(),
          label,
          1000 * true_frame.mesh_from_stated.translation().norm(),
          true_frame.mesh_from_stated.AngleRad() * 180 / M_PI,
          r.frame_ambiguous.empty() ? "" : "; ",
          r.frame_ambiguous.c_str(),
          1000 * whole,
          1000 * whole_icp,
          1000 * seen_mm,
          1000 * seen_icp,
          1000 * shift.norm(),
          Eigen::AngleAxisf(rot).angle() * 180 / M_PI);
    };
    if (ok_c) report(rc, "one pass");
    if (ok_2) report(r2, "two passes");
    std::fflush(stdout);
  }
  return 0;
}
