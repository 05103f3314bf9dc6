// sar track: find and follow parts with the depth sensor (docs/tracking.md). Prints the state
// and pose per frame; with --out, the projector image of each part's outline where the tracker
// says it is (nothing while it is lost).
#include <cmath>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "sar/assets/image.h"
#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/core/yaml.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/rig/projector_view.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sensing/frames.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/tracking.h"

namespace sar::app {
namespace {

class TrackCommand final : public Command {
 public:
  explicit TrackCommand(CLI::App& app) {
    cli = app.add_subcommand("track", "Find and track parts in 6 DoF with the depth sensor");
    cli->footer(
        "On the simulated rig the rig's parts are tracked; --move runs the seed's scenario (a hand covers the\n"
        "part, which is moved and turned 90 degrees, then uncovered). With a replay rig give --mesh.\n"
        "Example: sar track --rig sim --move --out out/track");
    cli->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    cli->add_option("--mesh", mesh_, "Replay rig: the part's mesh (metres)");
    cli->add_option("--frames", frames_, "Frames to process")->capture_default_str();
    cli->add_flag("--move", move_, "Simulated rig: cover, move and turn the part half-way through");
    cli->add_option("-o,--out", out_, "Write the projector's outline image every --every frames here");
    cli->add_option("--every", every_, "With --out: one image per this many frames")->capture_default_str();
    cli->add_option("--cache", cache_, "Folder for prepared part models")->capture_default_str();
    cli->add_option("--options", options_file_, "Tracker options (YAML, keys as in docs/tracking.md)");
    cli->add_option("--record", record_, "Also record the depth frames here (a replay rig's uri: docs/rig.md)");
  }

  int Run() override {
    const rig::Rig rig = devices::LoadCalibratedRig(rig_);
    auto platform = gfx::CreatePlatform();
    const tracking::TrackerOptions options = options_file_.empty()
                                                 ? tracking::TrackerOptions()
                                                 : tracking::LoadTrackerOptions(YamlNode::LoadFile(options_file_));
    MakeFolder(cache_, "--cache");
    struct Tracked {
      std::string name;
      std::shared_ptr<const Mesh> mesh;
      std::unique_ptr<tracking::PartTracker> tracker;
    };
    std::vector<Tracked> parts;
    std::unique_ptr<sim::Simulator> sim;
    std::unique_ptr<FrameSource> replay;
    if (rig.depth.driver == "sim") {
      rig::Rig r = rig;
      r.scene.hand.clear();
      rig::SimPart hand{
          "hand", cache_ + "/hand.glb", 1.0, {0.75, 0.58, 0.48}, Pose(Eigen::Quaterniond::Identity(), {2, 2, 1})};
      if (move_) {
        SaveGlb(hand.mesh, MakeHandMesh());
        r.scene.parts.push_back(hand);
      }
      sim = std::make_unique<sim::Simulator>(r, *platform);
      for (const rig::SimPart& p : rig.scene.parts) {
        if (!p.in_bin.empty()) continue;  // in storage: the parts that stand on the bench are tracked
        parts.push_back({p.name, std::make_shared<const Mesh>(LoadMesh(p.mesh)), nullptr});
      }
    } else {
      if (mesh_.empty())
        throw InputError({"", 0, 0, "--mesh"}, "a real or replayed sensor needs --mesh: the part to track");
      rig::Rig raw = rig;  // frames are recorded as read, and corrected below
      raw.depth.correction.reset();
      replay = devices::OpenDepthSource(raw);
      parts.push_back({"part", std::make_shared<const Mesh>(LoadMesh(mesh_)), nullptr});
    }
    if (parts.empty()) throw InputError({rig.source, 0, 0, "scene.parts"}, "the rig has no parts to track");
    for (Tracked& t : parts) {
      const auto model = registration::Model::Prepare(*t.mesh, 1.0, options.model, cache_);
      std::cout << "sar track: " << t.name << ": model " << model->points().size() << " points, "
                << model->keypoint_count() << " keypoints" << (model->loaded_from_cache() ? " (cached)" : "") << "\n";
      t.tracker = std::make_unique<tracking::PartTracker>(
          model, rig.depth.intrinsics, rig.depth.workbench_from_device, options);
    }
    std::unique_ptr<SceneRenderer> renderer;
    const View view = rig::ProjectorView(rig);
    if (!out_.empty()) {
      MakeFolder(out_, "--out");
      renderer = std::make_unique<SceneRenderer>(*platform);
    }
    const Pose start = sim && !parts.empty() ? sim->PartPose(parts[0].name) : Pose();
    std::unique_ptr<Recorder> recorder;
    if (!record_.empty()) {
      recorder = std::make_unique<Recorder>(record_);
      // What this session believed about the devices, for the replay's rig (calibration: FOLDER/calibration.yml).
      SaveCalibrationFile(record_ + "/calibration.yml", rig::CalibrationOf(rig));
    }
    int valid_frames = 0;
    for (int i = 0; i < frames_; ++i) {
      const double t = i / rig.depth.fps;
      std::optional<DepthFrame> frame;
      if (sim) {
        if (move_) ScriptScenario(*sim, parts[0].name, start, i);
        frame = sim->RenderDepth(t, static_cast<uint64_t>(i));
      } else {
        frame = replay->NextDepth();
        if (!frame) break;
      }
      if (recorder) recorder->Write(*frame);
      devices::CorrectDepth(rig, &*frame);
      Scene overlay;
      for (Tracked& p : parts) {
        const tracking::PoseEstimate e = p.tracker->Update(*frame);
        valid_frames += e.valid;
        const Eigen::Vector3d x = e.workbench_from_part.translation();
        const double yaw =
            std::atan2(e.workbench_from_part.RotationMatrix()(1, 0), e.workbench_from_part.RotationMatrix()(0, 0));
        std::printf("%5d %7.3f s  %-10s %-10s", i, e.timestamp_s, p.name.c_str(), tracking::ToString(e.state));
        if (e.valid) {
          std::printf(" x %7.4f y %7.4f z %7.4f m  yaw %7.2f deg  confidence %.2f  rmse %.1f mm",
                      x.x(),
                      x.y(),
                      x.z(),
                      yaw * 180 / M_PI,
                      e.confidence,
                      1000 * e.rmse_m);
          if (sim) {
            const Pose truth = sim->PartPose(p.name);
            std::printf("  (truth: %.1f mm off)", 1000 * (truth.translation() - x).norm());
          }
        } else {
          std::printf(" no pose: %s", e.reason.c_str());
        }
        std::printf("  %.1f ms\n", 1000 * e.seconds);
        if (e.valid) {
          SceneObject o;
          o.name = p.name;
          o.mesh = p.mesh;
          o.workbench_from_object = e.workbench_from_part;
          o.style.shading = gfx::Shading::kOutline;
          o.style.color = {0.1f, 1.0f, 0.2f, 1.0f};
          overlay.objects.push_back(o);
        }
      }
      if (renderer && i % every_ == 0) {
        SavePng(out_ + "/track_" + ZeroPadded(static_cast<uint64_t>(i), 4) + ".png", renderer->Render(overlay, view));
      }
    }
    if (recorder) recorder->Close();
    std::cout << "sar track: " << valid_frames << " of " << frames_ * parts.size() << " part-frames with a pose"
              << (out_.empty() ? "" : "; outline images in " + out_) << "\n";
    return 0;
  }

 private:
  static Mesh MakeHandMesh() { return MakeMesh({MakeBox({0.10f, 0.09f, 0.02f})}); }

  // Frames 0-19 still; 20-34 the hand covers the part, which is moved and turned 90 degrees at
  // frame 27; from 35 uncovered.
  static void ScriptScenario(sim::Simulator& sim, const std::string& part, const Pose& start, int i) {
    const Eigen::Vector3d& centre = start.translation();
    if (i == 20) sim.SetPartPose("hand", Pose(Eigen::Quaterniond::Identity(), centre + Eigen::Vector3d(0, 0, 0.11)));
    if (i == 27) {
      sim.SetPartPose(part,
                      Pose(Eigen::Quaterniond::Identity(), {0.06, 0.04, 0}) * start *
                          Pose::FromEulerXyz(0, 0, M_PI / 2, {0, 0, 0}));
      sim.SetPartPose("hand", Pose(Eigen::Quaterniond::Identity(), centre + Eigen::Vector3d(0.06, 0.04, 0.11)));
    }
    if (i == 35) sim.SetPartPose("hand", Pose(Eigen::Quaterniond::Identity(), {2, 2, 1}));
  }

  std::string rig_ = "sim", mesh_, out_, cache_ = "out/model_cache", options_file_, record_;
  int frames_ = 50, every_ = 5;
  bool move_ = false;
};

}  // namespace

std::unique_ptr<Command> AddTrackCommand(CLI::App& app) { return std::make_unique<TrackCommand>(app); }

}  // namespace sar::app
