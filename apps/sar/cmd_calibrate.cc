// sar calibrate capture | run: gray-code projector-camera calibration (docs/calibration.md).
#include <chrono>
#include <filesystem>
#include <iostream>
#include <thread>

#include "commands.h"
#include "sar/calib/capture_io.h"
#include "sar/calib/register_depth.h"
#include "sar/calib/validate.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/core/stats.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/gfx/render_target.h"
#include "sar/sensing/frames.h"
#include "sar/sim/simulator.h"

namespace sar::app {
namespace {

void Progress(const std::string& what, size_t done, size_t total) {
  const int width = 30;
  const int filled = static_cast<int>(width * done / std::max<size_t>(1, total));
  std::cout << "\r" << what << " [" << std::string(filled, '#') << std::string(width - filled, ' ') << "] " << done
            << "/" << total << std::flush;
  if (done == total) std::cout << "\n";
}

class CalibrateCommand final : public Command {
 public:
  explicit CalibrateCommand(CLI::App& app) {
    cli = app.add_subcommand("calibrate", "Calibrate the projector and camera with gray-code patterns");
    cli->require_subcommand(1);
    capture_ = cli->add_subcommand("capture", "Show the patterns for each board pose and save the camera images");
    capture_->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    capture_->add_option("-o,--out", folder_, "Capture folder (one sub-folder per pose)")->capture_default_str();
    capture_->add_option("--poses", poses_, "Number of board poses (5 or more; the simulated rig has 8)")
        ->capture_default_str();
    capture_->add_option("--settle-ms", settle_ms_, "Real rig: wait after showing a pattern, ms")
        ->capture_default_str();
    capture_
        ->add_option("--first-board",
                     first_board_,
                     "Real rig: where the first pose's board lies on the bench, X,Y,YAW (m, m, degrees: its origin "
                     "corner and the turn of its columns from +x); default: it defines the workbench frame")
        ->expected(3)
        ->delimiter(',');
    capture_->footer(
        "On the simulated rig the board is moved through poses that constrain the calibration well.\n"
        "On a real rig the patterns go fullscreen to the projector's monitor and you are asked to place\n"
        "the board before each pose. Then: sar calibrate run FOLDER");
    run_ = cli->add_subcommand("run", "Decode a capture folder and calibrate; write the calibration file");
    run_->add_option("folder", folder_, "Capture folder")->required();
    run_->add_option("-o,--out", out_, "Calibration file to write (default FOLDER/calibration.yml)");
    validate_ =
        cli->add_subcommand("validate", "Project squares onto the board's corners and measure how far off they land");
    validate_->add_option("calibration", calibration_, "Calibration file (camera and projector)")->required();
    validate_->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    validate_->add_option("-o,--out", folder_, "Folder for the heat map and the projected image")
        ->capture_default_str();
    depth_ = cli->add_subcommand("depth", "Register the depth sensor to the workbench; add it to the calibration file");
    depth_->add_option("calibration", calibration_, "Calibration file to add the sensor to")->required();
    depth_->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    depth_->footer(
        "Leave the board flat on the bench where the first calibration pose had it (it defines the\n"
        "workbench frame). Then point the rig file's depth device at the file:\n"
        "  depth: {calibration: calibration.yml, device: sensor, ...}");
    twin_ = cli->add_subcommand("twin",
                                "Calibrate the simulated rig on its twin (what `calibration: auto` does on first use)");
    twin_->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    twin_->add_option("-o,--out", out_, "Calibration file to write (default: the cache the runtime reads)");
    twin_->footer(
        "Captures the gray-code patterns at the twin's board poses, calibrates, registers the depth sensor,\n"
        "and prints how far the result lies from the twin's true devices (which the runtime never reads).");
    validate_->footer(
        "Place the board about 0.8 m from the projector, anywhere in its image. On the simulated rig it is\n"
        "placed 0.35 m above the bench, tilted. Good calibrations read well under 1 mm RMS.");
  }

  int Run() override {
    if (capture_->parsed()) return Capture();
    if (validate_->parsed()) return Validate();
    if (depth_->parsed()) return RegisterDepth();
    if (twin_->parsed()) return CalibrateTwin();
    return Calibrate();
  }

 private:
  int Capture() {
    const rig::Rig rig = rig::LoadRig(rig_);
    if (rig.camera.driver == "sim" && !first_board_.empty())
      throw InputError({"", 0, 0, "--first-board"}, "the simulated rig states where its first board lies");
    if (!rig.scene.has_chessboard && rig.camera.driver == "sim") {
      throw InputError({rig.source, 0, 0, "scene.chessboard"},
                       "the simulated rig needs a chessboard to calibrate with");
    }
    const PinholeCamera& pk = rig.projector.intrinsics;
    const calib::GrayCodePatterns patterns = calib::GrayCodePatterns::For(pk.width, pk.height);
    const std::vector<Image> all = patterns.All();
    calib::CaptureInfo info;
    info.projector_width = pk.width;
    info.projector_height = pk.height;
    info.board = {rig.scene.chessboard.inner_cols, rig.scene.chessboard.inner_rows, rig.scene.chessboard.square_m};
    std::filesystem::create_directories(folder_);
    std::cout << patterns.Count() << " patterns (" << patterns.column_bits << " column bits, " << patterns.row_bits
              << " row bits) for a " << pk.width << "x" << pk.height << " projector\n";
    if (rig.camera.driver == "sim") {
      auto platform = gfx::CreatePlatform();
      const rig::Rig clean = rig::WithOnlyTheBoard(rig);
      sim::Simulator sim(clean, *platform);
      const std::vector<Pose> poses = rig::CalibrationBoardPoses(clean.scene.chessboard);
      info.workbench_from_first_board = rig::WorkbenchFromFirstBoard(clean.scene.chessboard);
      const size_t n = std::min<size_t>(poses_, poses.size());
      for (size_t i = 0; i < n; ++i) {
        sim.SetChessboardPose(poses[i]);
        const std::string name = PoseName(i);
        calib::SavePoseCapture(folder_, name, sim.RenderCameraSequence(all, 0.0, 1000 * i));
        info.poses.push_back(name);
        Progress("capturing", i + 1, n);
      }
    } else {
      if (!first_board_.empty()) {
        // The printed face lies the paper's thickness above the bench, as on the twin.
        info.workbench_from_first_board =
            Pose(Eigen::Quaterniond(Eigen::AngleAxisd(first_board_[2] * M_PI / 180, Eigen::Vector3d::UnitZ())),
                 {first_board_[0], first_board_[1], rig::Chessboard::kThicknessM});
      }
      CaptureReal(rig, all, &info);
    }
    calib::SaveCaptureInfo(folder_, info);
    std::cout << "wrote " << info.poses.size() << " poses to " << folder_ << "; next: sar calibrate run " << folder_
              << "\n";
    return 0;
  }

  void CaptureReal(const rig::Rig& rig, const std::vector<Image>& all, calib::CaptureInfo* info) {
    auto camera = OpenVideoCapture(rig.camera.index, rig.camera.intrinsics);
    gfx::PlatformOptions po;
    po.kind = gfx::PlatformKind::kWindow;
    po.monitor = rig.projector.monitor;
    po.title = "sar calibrate";
    auto platform = gfx::CreatePlatform(po);
    gfx::RenderTarget frame(rig.projector.intrinsics.width, rig.projector.intrinsics.height, 1);
    int fw = 0, fh = 0;
    platform->FramebufferSize(&fw, &fh);
    for (int i = 0; i < poses_; ++i) {
      std::cout << "place the board for pose " << i + 1 << " of " << poses_
                << " (flat on the bench for the first; tilted differently each time), then press Enter: " << std::flush;
      std::string line;
      if (!std::getline(std::cin, line) || line == "q") break;
      std::vector<Image> images;
      for (size_t k = 0; k < all.size(); ++k) {
        frame.Upload(all[k]);
        frame.BlitToWindow(fw, fh);
        platform->SwapBuffers();
        platform->PollEvents();
        std::this_thread::sleep_for(std::chrono::milliseconds(settle_ms_));
        camera->NextColor();  // a frame exposed while the pattern changed
        auto shot = camera->NextColor();
        if (!shot) throw InputError({"", 0, 0, "camera"}, "the camera stopped delivering frames");
        images.push_back(shot->image);
        Progress("pose " + std::to_string(i + 1), k + 1, all.size());
      }
      const std::string name = PoseName(static_cast<size_t>(i));
      calib::SavePoseCapture(folder_, name, images);
      info->poses.push_back(name);
    }
  }

  int Calibrate() {
    const calib::CaptureInfo info = calib::LoadCaptureInfo(folder_);
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<calib::BoardView> views = calib::LoadAndDecode(folder_, info);
    for (const calib::BoardView& v : views) {
      SavePng(folder_ + "/" + v.name + "/decoded_columns.png", v.decoded.ColumnPicture(info.projector_width));
      SavePng(folder_ + "/" + v.name + "/decoded_rows.png", v.decoded.RowPicture(info.projector_height));
    }
    calib::ProjectorCalibrationOptions o;
    o.board = info.board;
    o.workbench_from_first_board = info.workbench_from_first_board;
    const calib::ProjectorCalibration c =
        calib::CalibrateProjectorCamera(views, info.projector_width, info.projector_height, o);
    const std::string out = out_.empty() ? folder_ + "/calibration.yml" : out_;
    SaveCalibrationFile(out, {{c.camera, c.projector}});
    std::cout << c.Report() << "decoded and calibrated " << views.size() << " poses in "
              << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\nwrote " << out
              << " (decoded maps: " << folder_ << "/pose_*/decoded_*.png)\n";
    return 0;
  }

  int Validate() {
    const DeviceCalibration camera = LoadDeviceCalibration(calibration_, "camera");
    const DeviceCalibration projector = LoadDeviceCalibration(calibration_, "projector");
    const rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig(rig_));
    const calib::BoardSpec board{
        rig.scene.chessboard.inner_cols, rig.scene.chessboard.inner_rows, rig.scene.chessboard.square_m};
    calib::ValidationReport v;
    if (rig.camera.driver == "sim") {
      auto platform = gfx::CreatePlatform();
      sim::Simulator sim(rig, *platform);
      const rig::Chessboard& b = rig.scene.chessboard;
      const Eigen::Vector3d centre((b.inner_cols - 1) * b.square_m / 2, (b.inner_rows - 1) * b.square_m / 2, 0);
      sim.SetChessboardPose(Pose::FromEulerXyz(12 * M_PI / 180, 0, 10 * M_PI / 180, {0.03, 0.12, 0.35}) *
                            Pose({Eigen::Quaterniond::Identity()}, -centre));
      uint64_t frame = 0;
      v = calib::ValidateCalibration(camera, projector, board, *platform, [&](const Image& shown) {
        return sim.RenderCamera(shown, 0.0, frame++).frame.image;
      });
    } else {
      auto source = OpenVideoCapture(rig.camera.index, rig.camera.intrinsics);
      gfx::PlatformOptions po;
      po.kind = gfx::PlatformKind::kWindow;
      po.monitor = rig.projector.monitor;
      auto platform = gfx::CreatePlatform(po);
      gfx::RenderTarget frame(projector.intrinsics.width, projector.intrinsics.height, 1);
      int fw = 0, fh = 0;
      platform->FramebufferSize(&fw, &fh);
      v = calib::ValidateCalibration(camera, projector, board, *platform, [&](const Image& shown) {
        frame.Upload(shown);
        frame.BlitToWindow(fw, fh);
        platform->SwapBuffers();
        std::this_thread::sleep_for(std::chrono::milliseconds(settle_ms_));
        source->NextColor();
        auto shot = source->NextColor();
        if (!shot) throw InputError({"", 0, 0, "camera"}, "the camera stopped delivering frames");
        return shot->image;
      });
    }
    std::filesystem::create_directories(folder_);
    SavePng(folder_ + "/validation_heat_map.png", v.heat_map);
    SavePng(folder_ + "/validation_projected.png", v.projected);
    std::cout << "validation at " << v.board_distance_m << " m: projected squares land " << v.rms_mm << " mm RMS, "
              << v.max_mm << " mm at worst from the printed corners (" << v.offsets_mm.size() << " corners)\nwrote "
              << folder_ << "/validation_heat_map.png (green 0 mm .. red 2 mm)\n";
    return 0;
  }

  int RegisterDepth() {
    CalibrationFile file = LoadCalibrationFile(calibration_);
    const rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig(rig_));
    if (rig.depth.driver != "sim") {
      throw InputError({rig.source, 0, 0, "depth.driver"},
                       "registering a live sensor needs its IR stream, which the OpenNI2 driver does not read yet; "
                       "calibrate on the simulated rig or give the sensor's pose in the rig file");
    }
    auto platform = gfx::CreatePlatform();
    sim::Simulator sim(rig, *platform);
    sim.SetChessboardPose(rig::CalibrationBoardPoses(rig.scene.chessboard)[0]);  // where the first pose had it
    const calib::BoardSpec board{
        rig.scene.chessboard.inner_cols, rig.scene.chessboard.inner_rows, rig.scene.chessboard.square_m};
    const calib::DepthRegistration reg =
        calib::RegisterDepthSensor(sim.RenderDepthInfrared(0.0, 0), sim.RenderDepth(0.0, 0), board);
    DeviceCalibration sensor;
    sensor.name = "sensor";
    sensor.intrinsics = rig.depth.intrinsics;
    sensor.workbench_from_device = rig::WorkbenchFromFirstBoard(rig.scene.chessboard) * reg.workbench_from_sensor;
    std::erase_if(file.devices, [](const DeviceCalibration& d) { return d.name == "sensor"; });
    file.devices.push_back(sensor);
    SaveCalibrationFile(calibration_, file);
    const Eigen::Vector3d p = reg.workbench_from_sensor.translation();
    std::cout << "depth sensor at (" << p.x() << ", " << p.y() << ", " << p.z()
              << ") m in the workbench frame; depth plane " << (reg.Consistent() ? "agrees" : "DISAGREES")
              << " with the IR pose (" << reg.plane_angle_deg << " deg, " << reg.plane_offset_mm << " mm; "
              << reg.plane_points << " readings, noise " << reg.plane_rms_mm << " mm RMS)\nadded device 'sensor' to "
              << calibration_ << "\n";
    return 0;
  }

  int CalibrateTwin() {
    const rig::Rig rig = rig::LoadRig(rig_);
    if (rig.projector.driver != "sim" || rig.camera.driver != "sim" || rig.depth.driver != "sim")
      throw InputError({rig.source, 0, 0, ""}, "sar calibrate twin needs a simulated rig (every driver sim)");
    const auto t0 = std::chrono::steady_clock::now();
    const devices::TwinCalibration t = devices::CalibrateTwin(rig);
    const std::string out = out_.empty() ? devices::TwinCalibrationPath(rig) : out_;
    SaveCalibrationFile(out, t.file);  // atomically, creating the folder
    std::cout << t.report;
    // The twin's truth, for people (the runtime reads only the file).
    const rig::Rig truth = sim::TwinTruth(rig);
    const auto compare = [&](const char* what,
                             const char* name,
                             const rig::DeviceModel& design,
                             const Pose& true_pose,
                             const PinholeCamera& true_k) {
      const DeviceCalibration* d = t.file.Find(name);
      const double mounting_mm = (design.workbench_from_device.translation() - true_pose.translation()).norm() * 1000;
      std::cout << "  " << what << ": calibrated pose " << TranslationError(d->workbench_from_device, true_pose) * 1000
                << " mm, " << RotationErrorRad(d->workbench_from_device, true_pose) * 180 / M_PI
                << " deg from the truth (the mounting moved it " << mounting_mm << " mm from the rig file); fx "
                << 100 * (d->intrinsics.fx / true_k.fx - 1) << " %, cx " << d->intrinsics.cx - true_k.cx << " px\n";
    };
    std::cout << "against the twin's true devices:\n";
    compare("projector",
            "projector",
            rig.scene.design.projector,
            truth.projector.workbench_from_device,
            truth.projector.intrinsics);
    compare("camera", "camera", rig.scene.design.camera, truth.camera.workbench_from_device, truth.camera.intrinsics);
    compare(
        "depth sensor", "sensor", rig.scene.design.depth, truth.depth.workbench_from_device, truth.depth.intrinsics);
    const std::vector<double> heights = {0.0, 0.05, 0.10, 0.15};
    const Eigen::AlignedBox2d area(Eigen::Vector2d(-0.35, 0.0), Eigen::Vector2d(0.35, 0.45));
    rig::Rig believed = rig;
    rig::ApplyCalibration(t.file, &believed);
    std::cout << "overlay (where the projector's light lands against where it should, x -0.35..0.35 m, y 0..0.45 m):\n";
    for (const sim::OverlayErrorAtHeight& h :
         sim::OverlayError(truth.projector, believed.projector, heights, area, 0.01)) {
      std::vector<double> mm;
      for (const double e : h.error_m) mm.push_back(e * 1000);
      const Summary s = Summarise(mm);
      std::cout << "  " << h.height_m * 100 << " cm above the bench: median " << s.median << " mm, p95 " << s.p95
                << " mm, max " << s.max << " mm (" << s.count << " points)\n";
    }
    std::cout << "calibrated the twin in "
              << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s; wrote " << out
              << "\n";
    return 0;
  }

  static std::string PoseName(size_t i) { return "pose_" + ZeroPadded(i, 2); }

  CLI::App *capture_ = nullptr, *run_ = nullptr, *validate_ = nullptr, *depth_ = nullptr, *twin_ = nullptr;
  std::string rig_ = "sim", folder_ = "out/calibration", out_, calibration_;
  int poses_ = 8, settle_ms_ = 200;
  std::vector<double> first_board_;  ///< x, y (m), yaw (deg) of the first board on the bench
};

}  // namespace

std::unique_ptr<Command> AddCalibrateCommand(CLI::App& app) { return std::make_unique<CalibrateCommand>(app); }

}  // namespace sar::app
