// sar scan: a part's mesh from depth (+ colour) frames (docs/scanning.md): the part turned on a
// turntable or a hand-held sensor moved round it, on the simulated rig, from a recording, or
// live; segmented, registered, closed by a pose graph, fused and meshed; with its outline.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "commands.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/core/stats.h"
#include "sar/core/yaml.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/recon/outline.h"
#include "sar/recon/scanner.h"
#include "sar/scene/picture.h"
#include "sar/sensing/frames.h"
#include "sar/sim/scan_path.h"

namespace sar::app {
namespace {

class ScanCommand final : public Command {
 public:
  explicit ScanCommand(CLI::App& app) {
    cli = app.add_subcommand("scan",
                             "Scan a part into a mesh (turntable or hand-held depth sensor) and make its outline");
    cli->footer(
        "On the simulated rig (--rig sim) --part stands on a turntable in front of a fixed RGB-D sensor, or a\n"
        "hand-held sensor is moved once round it (--trajectory handheld); the result is compared with the true mesh.\n"
        "A rig whose depth driver is 'replay' scans a recording (sar scan --record DIR writes one), 'openni2' a live "
        "sensor.\n"
        "--passes 2: after the first turn the scanner says how to lay the part (the turn that shows most of what\n"
        "the first pass guessed; a picture of it: OUT/next_rest.png); the part is laid so (the twin does it on its\n"
        "own; live, press Enter) and scanned again; the passes are registered and fused, so the underside is seen.\n"
        "Writes OUT/scan.glb and scan.ply (watertight, vertex colours: the fused surface closed by the free space\n"
        "the views saw; --poisson: Poisson's), seen.glb and seen.png (guessed surface magenta), tsdf.ply (the fused\n"
        "TSDF's marching-tetrahedra surface, open where unseen),\n"
        "outline.glb (its curvature outline), scan.png and report.yaml. A scan that lost tracking or left a side\n"
        "unseen is written as scan.partial.* and exits 3.\n"
        "Example: sar scan --rig sim --part content/demo/gearbox_housing.glb --out out/scan");
    cli->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    cli->add_option("--part", part_, "Simulated rig: the part to scan (mesh, metres)")->capture_default_str();
    cli->add_option("--trajectory", trajectory_, "Simulated rig: turntable | handheld")->capture_default_str();
    cli->add_option("--frames", frames_, "Simulated rig: frames per full turn (the scan ends on the first view again)")
        ->capture_default_str();
    cli->add_option("--passes", passes_, "Scan the part this many times, turned over between passes (1 or 2)")
        ->capture_default_str()
        ->check(CLI::Range(1, 2));
    cli->add_option("--background", background_, "Turntable: frames of the empty scene taken first (0: none)")
        ->capture_default_str();
    cli->add_option(
        "--take-away", take_away_, "Simulated rig: the part is lifted away at this frame (tracking is lost)");
    cli->add_option("--max-frames", max_frames_, "Replay or live: stop a pass after this many frames")
        ->capture_default_str();
    cli->add_option("--record", record_, "Also record the frames here (a replay rig's uri)");
    cli->add_option("-o,--out", out_, "Folder to write")->capture_default_str();
    cli->add_flag("--poisson",
                  options_.poisson,
                  "Deliver Poisson's smooth mesh (its base filled under the whole shadow of the part) instead of the "
                  "fused surface closed by the free space the views saw");
    cli->add_option("--poisson-depth", options_.poisson_depth, "Octree depth of the Poisson mesh")
        ->capture_default_str();
    cli->add_option("--voxel", options_.fusion.voxel_m, "TSDF voxel, metres")->capture_default_str();
    cli->add_flag("--no-color", no_color_, "Do not use the colour camera");
    cli->add_flag("-v,--verbose", verbose_, "A line per frame");
  }

  int Run() override {
    const rig::Rig rig = devices::LoadCalibratedRig(rig_);
    auto platform = gfx::CreatePlatform();
    recon::Scanner scanner(rig.depth.intrinsics, options_);
    std::unique_ptr<Recorder> recorder;
    if (!record_.empty()) {
      recorder = std::make_unique<Recorder>(record_);
      // What this session believed about the devices, for the replay's rig (calibration: FOLDER/calibration.yml).
      SaveCalibrationFile(record_ + "/calibration.yml", rig::CalibrationOf(rig));
    }
    std::unique_ptr<sim::Simulator> sim;
    std::unique_ptr<FrameSource> source;
    sim::ScanPath path;
    std::optional<Mesh> truth;
    std::vector<Pose> truth_part_from_depth;  // per frame given to the scanner (the twin)
    size_t pass_first_frame = 0;
    int total = 0;
    Pose depth_from_camera = rig.depth.workbench_from_device.Inverse() * rig.camera.workbench_from_device;
    if (rig.depth.driver == "sim") {
      path.kind = sim::ParseScanPathKind(trajectory_);
      path.part = "scanned part";
      path.frames = frames_;
      rig::Rig r = rig;
      r.scene.hand.clear();
      r.scene.parts.clear();
      rig::SimPart part;
      part.name = path.part;
      part.mesh = part_;
      part.albedo = {0.7, 0.45, 0.2};
      r.scene.parts.push_back(part);
      truth = LoadMesh(part_);
      sim = std::make_unique<sim::Simulator>(r, *platform);
      total = path.frames + 1;
      depth_from_camera = path.depth_from_camera;
      if (path.kind == sim::ScanPathKind::kTurntable) {
        for (int k = 0; k < background_; ++k) {
          DepthFrame empty = sim::CaptureEmptyScene(*sim, path, k);
          devices::CorrectDepth(rig, &empty);
          scanner.AddBackground(empty);
        }
      }
    } else {
      rig::Rig raw = rig;  // frames are recorded as read, and corrected below
      raw.depth.correction.reset();
      source = devices::OpenDepthSource(raw);
      if (rig.depth.driver == "replay") {
        if (auto offset = LoadColorOffset(rig.depth.uri)) depth_from_camera = *offset;
      }
      total = max_frames_;
    }
    if (!no_color_) scanner.SetColorCamera({rig.camera.intrinsics, depth_from_camera});
    if (recorder) SaveColorOffset(record_, depth_from_camera);
    std::printf("sar scan: %s, %s\n",
                sim ? ("simulated " + trajectory_ + " scan of " + part_).c_str() : source->Describe().c_str(),
                sim ? (std::to_string(total) + " frames").c_str() : "until the recording ends");
    const bool tty = isatty(STDOUT_FILENO) != 0;
    // Where each pass starts: a replay says so in its passes.yaml; otherwise the passes asked for.
    std::vector<uint64_t> replay_starts;
    if (rig.depth.driver == "replay") {
      replay_starts = LoadPassStarts(rig.depth.uri);
      if (static_cast<int>(replay_starts.size()) < passes_) {
        throw InputError({rig.depth.uri + "/passes.yaml", 0, 0, "pass_starts"},
                         "--passes " + std::to_string(passes_) + " asked, but the recording holds " +
                             std::to_string(replay_starts.size()) + " pass(es)");
      }
    }
    std::vector<uint64_t> starts;  // recorded, when recording
    int registered = 0;
    uint64_t read = 0;  // depth frames read from a replay or live source
    for (int pass = 0; pass < passes_; ++pass) {
      if (pass > 0) {
        // How to lay it: the rest in which the views would see most of what this pass guessed,
        // with a picture of it (the pass's mesh laid so, guessed magenta).
        const recon::RestSuggestion asked = scanner.SuggestRest();
        if (asked.ok) {
          MakeFolder(out_, "--out");
          SceneRenderer renderer(*platform);
          SaveMeshPicture(renderer,
                          asked.laid,
                          gfx::Shading::kLit,
                          Eigen::Vector4f::Ones(),
                          PictureView(asked.laid.Bounds()),
                          out_ + "/next_rest.png");
          std::printf(
              "sar scan: pass %d: turn the part over, %s (of what pass %d guessed, %.0f %% then faces the "
              "sensor; the picture: %s/next_rest.png)\n",
              pass + 1,
              asked.words.c_str(),
              pass,
              100 * asked.guessed_shown,
              out_.c_str());
        } else {
          std::printf(
              "sar scan: pass %d: turn the part over (no rest to suggest: %s)\n", pass + 1, asked.reason.c_str());
        }
        if (sim) {
          std::string how;
          const auto& fr = scanner.frames();
          size_t first = pass_first_frame;
          while (first < fr.size() && !fr[first].registered) ++first;
          if (asked.ok && first < fr.size()) {
            // The twin's operator lays the true part as the picture shows (its own rest nearest it).
            const Pose part_from_object = truth_part_from_depth[first] * fr[first].object_from_depth.Inverse();
            path.rest = sim::LaidAsAsked(*truth, part_from_object.rotation() * asked.down, &how);
          } else {
            path.rest = sim::TurnedOver(*truth, &how);
          }
          std::printf("sar scan: pass %d: the twin lays it %s\n", pass + 1, how.c_str());
        } else if (rig.depth.driver == "replay") {
          // Frames left in the last pass (after tracking was lost) are skipped.
          while (read < replay_starts[pass] && source->NextDepth()) {
            ++read;
            if (source->HasColor()) source->NextColor();
          }
          std::printf("sar scan: pass %d (the recording's frames from %llu)\n",
                      pass + 1,
                      static_cast<unsigned long long>(read));
        } else {
          std::printf("sar scan: pass %d: turn the part over, set it down in view, then press Enter\n", pass + 1);
          std::fflush(stdout);
          std::string line;
          std::getline(std::cin, line);
        }
        scanner.NextPass();
      }
      pass_first_frame = scanner.frames().size();
      starts.push_back(read);
      const uint64_t pass_end = rig.depth.driver == "replay" && pass + 1 < static_cast<int>(replay_starts.size())
                                    ? replay_starts[pass + 1]
                                    : UINT64_MAX;
      for (int j = 0; j < total; ++j) {
        const int k = pass * total + j;  // the twin's capture index: a second pass turns on from the first
        std::optional<DepthFrame> depth;
        std::optional<ColorFrame> color;
        if (sim) {
          const bool want_color = !no_color_ && k % 4 == 0;
          sim::ScanCapture c = sim::CaptureScan(*sim, path, k, want_color);
          truth_part_from_depth.push_back(c.workbench_from_part.Inverse() * c.workbench_from_depth);
          if (take_away_ >= 0 && k >= take_away_) {  // lifted off: the same view without the part
            sim->SetPartPose(path.part, Pose(Eigen::Quaterniond::Identity(), {0, 0, -10}));
            c.depth = sim->RenderDepth(k / 30.0, static_cast<uint64_t>(k));
            c.depth.index = static_cast<uint64_t>(k);
          }
          depth = std::move(c.depth);
          if (want_color) color = std::move(c.color);
        } else {
          if (read >= pass_end) break;
          depth = source->NextDepth();
          if (!depth) break;
          ++read;
          if (source->HasColor()) color = source->NextColor();
        }
        if (recorder) {
          recorder->Write(*depth);
          if (color) recorder->Write(*color);
        }
        devices::CorrectDepth(rig, &*depth);
        const recon::ScanFrame& f = scanner.Add(*depth, color ? &*color : nullptr);
        registered += f.registered;
        if (verbose_ || !f.registered || j % 10 == 0 || j + 1 == total) {
          char line[300];
          const std::string of = sim ? std::to_string(total) : std::string("?");
          const std::string pass_tag = passes_ > 1 ? "pass " + std::to_string(pass + 1) + ", " : "";
          if (f.registered) {
            std::snprintf(line,
                          sizeof line,
                          "%sframe %d/%s: %s, %d part readings, %.0f %% within 5 mm, rms %.2f mm%s",
                          pass_tag.c_str(),
                          j + 1,
                          of.c_str(),
                          f.method.c_str(),
                          f.part_points,
                          100 * f.inlier_fraction,
                          1000 * f.rmse_m,
                          f.keyframe ? ", keyframe" : "");
          } else {
            std::snprintf(line,
                          sizeof line,
                          "%sframe %d/%s: NOT registered: %s",
                          pass_tag.c_str(),
                          j + 1,
                          of.c_str(),
                          f.reason.c_str());
          }
          std::printf("%s%s%s", tty ? "\r\033[K" : "", line, tty && f.registered && !verbose_ ? "" : "\n");
          std::fflush(stdout);
        }
        if (scanner.lost()) {
          std::printf("\nsar scan: tracking lost: %s stops at frame %d\n",
                      passes_ > 1 ? ("pass " + std::to_string(pass + 1)).c_str() : "the scan",
                      j + 1);
          break;
        }
      }
      if (tty) std::printf("\n");
    }
    if (recorder && passes_ > 1) SavePassStarts(record_, starts);
    if (recorder) recorder->Close();
    std::printf("sar scan: %d of %zu frames registered; fusing and meshing...\n", registered, scanner.frames().size());
    const recon::ScanResult r = scanner.Finish();
    if (r.outcome == recon::ScanOutcome::kNoPart || r.outcome == recon::ScanOutcome::kTooFewFrames) {
      // Nothing to mesh: the input (the bench, the frames) is the problem.
      throw InputError({"", 0, 0, "scan"}, r.reason);
    }
    MakeFolder(out_, "--out");
    const std::string stem = out_ + (r.complete ? "/scan" : "/scan.partial");
    Mesh mesh = r.mesh;
    mesh.source = stem + ".glb";
    SaveGlb(stem + ".glb", mesh);
    SavePly(stem + ".ply", mesh);
    SavePly(out_ + (r.complete ? "/tsdf.ply" : "/tsdf.partial.ply"), r.tsdf_mesh);
    const recon::CurvatureMesh outline = recon::ComputeOutline(mesh, recon::OutlineOptions());
    SaveGlb(out_ + (r.complete ? "/outline.glb" : "/outline.partial.glb"), recon::ToMesh(outline, "scan outline"));
    SceneRenderer renderer(*platform);
    SaveMeshPicture(
        renderer, mesh, gfx::Shading::kLit, Eigen::Vector4f::Ones(), PictureView(mesh.Bounds()), stem + ".png");
    size_t seen = 0;
    for (uint8_t s : r.seen) seen += s;
    if (!r.seen.empty()) {
      // Where the mesh is a guess: the seen surface grey, the guessed magenta (unseen, or the base).
      Mesh marked = mesh;
      MeshPrimitive& p = marked.primitives[0];
      p.colors.resize(p.positions.size());
      for (size_t i = 0; i < p.colors.size(); ++i)
        p.colors[i] = r.seen[i] ? Eigen::Vector4f(0.75f, 0.75f, 0.75f, 1) : Eigen::Vector4f(0.9f, 0.1f, 0.8f, 1);
      const std::string seen_stem = out_ + (r.complete ? "/seen" : "/seen.partial");
      SaveGlb(seen_stem + ".glb", marked);
      SaveMeshPicture(renderer,
                      marked,
                      gfx::Shading::kLit,
                      Eigen::Vector4f::Ones(),
                      PictureView(marked.Bounds()),
                      seen_stem + ".png");
    }
    if (options_.poisson) {
      std::printf(
          "sar scan: TSDF surface %zu triangles (%zu points for Poisson); Poisson mesh %zu vertices, %zu triangles, "
          "%s\n",
          r.tsdf_mesh.TriangleCount(),
          r.surface.points.size(),
          mesh.VertexCount(),
          mesh.TriangleCount(),
          r.watertight ? "watertight" : "NOT watertight");
    } else {
      std::printf(
          "sar scan: mesh %zu vertices, %zu triangles, %s; %.1f %% of its vertices seen, the rest guessed (seen.png: "
          "magenta); %zu voxels seen empty\n",
          mesh.VertexCount(),
          mesh.TriangleCount(),
          r.watertight ? "watertight" : "NOT watertight",
          100.0 * seen / std::max<size_t>(1, r.seen.size()),
          r.empty_voxels);
    }
    std::printf(
        "sar scan: %d keyframes, %d loop edges, %d feature-search fallbacks; loop residual %.2f -> %.2f mm; views "
        "cover %.0f deg; %d of %d passes turned about one axis (a turntable)\n",
        r.keyframes,
        r.loop_edges,
        r.fallbacks,
        1000 * r.loop_residual_before_m,
        1000 * r.loop_residual_after_m,
        r.coverage_deg,
        r.turntable_passes,
        r.passes);
    const size_t n = std::max<size_t>(1, scanner.frames().size());
    std::printf(
        "sar scan: times: registration %.1f ms/frame, pose graph %.2f s, TSDF integration %.1f ms/frame, marching "
        "tetrahedra %.2f s, "
        "%s %.2f s, colour %.2f s\n",
        1000 * r.register_s / n,
        r.graph_s,
        1000 * r.integrate_s / n,
        r.surface_s,
        options_.poisson ? "Poisson" : "free space and closing",
        r.mesh_s,
        r.color_s);
    std::ostringstream report;
    report.precision(6);
    report << "# sar scan report\ncomplete: " << (r.complete ? "true" : "false") << "\n";
    if (!r.complete) report << "reason: \"" << r.reason << "\"\n";
    report << "frames: " << scanner.frames().size() << "\nregistered: " << registered << "\nkeyframes: " << r.keyframes
           << "\nloop_edges: " << r.loop_edges << "\nfallbacks: " << r.fallbacks << "\ncoverage_deg: " << r.coverage_deg
           << "\nturntable_passes: " << r.turntable_passes << "\nloop_residual_before_m: " << r.loop_residual_before_m
           << "\nloop_residual_after_m: " << r.loop_residual_after_m
           << "\nwatertight: " << (r.watertight ? "true" : "false") << "\nvertices: " << mesh.VertexCount()
           << "\ntriangles: " << mesh.TriangleCount() << "\nmesher: " << (options_.poisson ? "poisson" : "carved")
           << "\n";
    if (!r.seen.empty()) report << "seen_vertices: " << seen << "\nempty_voxels: " << r.empty_voxels << "\n";
    report << "passes: " << r.passes << "\n";
    for (size_t i = 0; i < r.joins.size(); ++i) {
      const auto& j = r.joins[i];
      if (j.joined) {
        std::printf(
            "sar scan: pass %zu joined the first: %.0f %% of its surface within 5 mm of the first's, rms %.2f mm; "
            "%.2f %% of the surface seen through by the other pass (the least of %d fits that overlap as well)\n",
            i + 2,
            100 * j.overlap,
            1000 * j.rmse_m,
            100 * j.seen_through,
            j.fits);
      } else {
        std::printf("sar scan: %s\n", j.reason.c_str());
      }
      report << "pass" << i + 2 << "_joined: " << (j.joined ? "true" : "false") << "\npass" << i + 2
             << "_overlap: " << j.overlap << "\npass" << i + 2 << "_seen_through: " << j.seen_through << "\n";
    }
    if (!r.frame_ambiguous.empty()) {
      std::printf("sar scan: the scan frame: %s\n", r.frame_ambiguous.c_str());
      report << "frame_ambiguous: \"" << r.frame_ambiguous << "\"\n";
    }
    if (truth && r.complete) {
      // The simulated rig knows the truth: the mesh against it, both ways (the first frame's true
      // pose puts the scan in the part's frame).
      const Pose part_from_object = truth_part_from_depth.front() * r.frames.front().object_from_depth.Inverse();
      Mesh placed = mesh;
      for (auto& p : placed.primitives[0].positions) p = (part_from_object * p.cast<double>()).cast<float>();
      std::vector<Eigen::Vector3f> rs, rn;
      recon::SampleSurface(placed, 0.001, &rs, &rn);
      const std::vector<double> d = recon::DistancesToMesh(rs, *truth);
      std::printf("sar scan: against the true mesh (simulated rig): mesh to truth mean %.2f mm, p95 %.2f mm\n",
                  1000 * Mean(d),
                  1000 * Percentile(d, 0.95));
      report << "truth_mean_m: " << Mean(d) << "\ntruth_p95_m: " << Percentile(d, 0.95) << "\n";
      if (seen > 0) {
        // The surface the sensor saw (its vertices), apart from what was guessed.
        std::vector<Eigen::Vector3f> seen_points;
        const auto& positions = placed.primitives[0].positions;
        for (size_t i = 0; i < positions.size(); ++i) {
          if (r.seen[i]) seen_points.push_back(positions[i]);
        }
        const std::vector<double> ds = recon::DistancesToMesh(seen_points, *truth);
        std::printf("sar scan: the surface seen (its vertices) to truth mean %.2f mm, p95 %.2f mm\n",
                    1000 * Mean(ds),
                    1000 * Percentile(ds, 0.95));
        report << "seen_truth_mean_m: " << Mean(ds) << "\nseen_truth_p95_m: " << Percentile(ds, 0.95) << "\n";
      }
      // The frame's own error: the stated frame's rule on the true part where it stood (in the
      // scan's frame, by the twin's truth) against the scan's frame.
      MeshPrimitive truth_in_scan;
      const Pose object_from_part = part_from_object.Inverse();
      for (const MeshPrimitive& p : truth->primitives) {
        const auto base = static_cast<uint32_t>(truth_in_scan.positions.size());
        for (const auto& v : p.positions)
          truth_in_scan.positions.push_back((object_from_part * v.cast<double>()).cast<float>());
        for (uint32_t i : p.indices) truth_in_scan.indices.push_back(base + i);
      }
      const recon::StatedFrame true_frame = recon::FindStatedFrame(truth_in_scan);
      const double frame_mm = 1000 * true_frame.mesh_from_stated.translation().norm();
      const double frame_deg = true_frame.mesh_from_stated.AngleRad() * 180 / M_PI;
      std::printf(
          "sar scan: the scan's frame against the same rule on the true part: %.2f mm, %.2f deg (the frame's own "
          "error; the distances above are the shape's, the truth placed by the twin's poses)\n",
          frame_mm,
          frame_deg);
      report << "frame_error_m: " << frame_mm / 1000 << "\nframe_error_deg: " << frame_deg << "\n";
    }
    WriteFileAtomically(out_ + "/report.yaml", report.str());
    if (!r.complete) {
      std::printf("sar scan: INCOMPLETE: %s\nsar scan: wrote %s.glb, .ply, .png (partial) and report.yaml\n",
                  r.reason.c_str(),
                  stem.c_str());
      return kExitIncomplete;
    }
    std::printf("sar scan: wrote %s/scan.glb, scan.ply, scan.png, %stsdf.ply, outline.glb, report.yaml\n",
                out_.c_str(),
                r.seen.empty() ? "" : "seen.glb, seen.png, ");
    return 0;
  }

 private:
  std::string rig_ = "sim", part_ = SAR_CONTENT_DIR "/demo/gearbox_housing.glb", trajectory_ = "turntable", record_,
              out_ = "out/scan";
  int frames_ = 120, background_ = 3, take_away_ = -1, max_frames_ = 100000, passes_ = 1;
  bool no_color_ = false, verbose_ = false;
  recon::ScanOptions options_;
};

}  // namespace

std::unique_ptr<Command> AddScanCommand(CLI::App& app) { return std::make_unique<ScanCommand>(app); }

}  // namespace sar::app
