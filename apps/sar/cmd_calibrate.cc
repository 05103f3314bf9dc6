// sar calibrate capture | run: gray-code projector-camera calibration (docs/calibration.md).
#include <chrono>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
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

// workbench_from_first_board from --first-board X,Y,YAW (m, m, degrees). The printed face lies
// the paper's thickness above the bench, as on the twin.
Pose FirstBoardPose(const std::vector<double>& x_y_yaw) {
  return Pose(Eigen::Quaterniond(Eigen::AngleAxisd(x_y_yaw[2] * M_PI / 180, Eigen::Vector3d::UnitZ())),
              {x_y_yaw[0], x_y_yaw[1], rig::Chessboard::kThicknessM});
}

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
    validate_ = cli->add_subcommand("validate",
                                    "Project squares onto the board over the work volume and measure where they land");
    validate_->add_option(
        "calibration", calibration_, "Calibration file (camera and projector); default: the one the rig file names");
    validate_->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    validate_->add_option("-o,--out", folder_, "Folder for the error maps, a heat map and a projected image")
        ->capture_default_str();
    validate_->add_option("--heights", heights_, "Heights of the board's face above the bench, m")
        ->delimiter(',')
        ->capture_default_str();
    validate_->add_option("--grid", grid_, "Board places per side at each height (grid x grid)")
        ->check(CLI::Range(1, 6))
        ->capture_default_str();
    depth_ = cli->add_subcommand("depth", "Register the depth sensor to the workbench; add it to the calibration file");
    depth_->add_option("calibration", calibration_, "Calibration file to add the sensor to (made when missing)")
        ->required();
    depth_->add_option("--rig", rig_, "Rig file, or 'sim'")->capture_default_str();
    depth_
        ->add_option("--first-board",
                     first_board_,
                     "Real rig: where the board lies, X,Y,YAW as given to `capture --first-board` for its first pose; "
                     "default: its origin corner is the workbench origin")
        ->expected(3)
        ->delimiter(',');
    depth_->add_option(
        "--record",
        record_,
        "Also record the infrared and depth frames read here: a replay rig's uri (depth.driver: replay)");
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
        "The board is laid flat at a grid of places over the part of the bench both devices see, at each\n"
        "height (on blocks); on a real rig you are asked to place it each time, on the simulated rig it is\n"
        "placed for you and the measurement is compared with the twin's truth. Good calibrations read\n"
        "p95 under 1 mm at every height.");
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
    MakeFolder(folder_, "--out");
    std::cout << patterns.Count() << " patterns (" << patterns.column_bits << " column bits, " << patterns.row_bits
              << " row bits) for a " << pk.width << "x" << pk.height << " projector\n";
    if (rig.camera.driver == "sim") {
      auto platform = gfx::CreatePlatform();
      const rig::Rig clean = rig::WithOnlyTheBoard(rig);
      sim::Simulator sim(clean, *platform);
      // A real projector output in front of the twin: the patterns go fullscreen to the monitor,
      // and the twin's camera sees what the monitor shows, read back from the window.
      std::unique_ptr<gfx::Platform> window;
      std::unique_ptr<gfx::RenderTarget> frame;
      if (rig.projector.driver == "window") {
        window = devices::OpenProjectorWindow(rig, "sar calibrate capture");
        frame = std::make_unique<gfx::RenderTarget>(pk.width, pk.height, 1);
      }
      const std::vector<Pose> poses = rig::CalibrationBoardPoses(clean.scene.chessboard);
      info.workbench_from_first_board = rig::WorkbenchFromFirstBoard(clean.scene.chessboard);
      const size_t n = std::min<size_t>(poses_, poses.size());
      for (size_t i = 0; i < n; ++i) {
        sim.SetChessboardPose(poses[i]);
        const std::string name = PoseName(i);
        std::vector<Image> shown;
        if (window) {
          for (const Image& pattern : all) shown.push_back(ShowOnWindow(*window, *frame, pattern));
        }
        calib::SavePoseCapture(folder_, name, sim.RenderCameraSequence(window ? shown : all, 0.0, 1000 * i));
        info.poses.push_back(name);
        Progress("capturing", i + 1, n);
      }
      if (window) window->MakeCurrent(), frame.reset();  // its GL objects belong to the window's context
    } else {
      if (!first_board_.empty()) {
        info.workbench_from_first_board = FirstBoardPose(first_board_);
      }
      CaptureReal(rig, all, &info);
    }
    calib::SaveCaptureInfo(folder_, info);
    std::cout << "wrote " << info.poses.size() << " poses to " << folder_ << "; next: sar calibrate run " << folder_
              << "\n";
    return 0;
  }

  // The rig's camera through its driver, with its controls set; what the device refused is said.
  static std::unique_ptr<FrameSource> OpenRealCamera(const rig::Rig& rig) {
    std::vector<std::string> refused;
    auto camera = devices::OpenCameraSource(rig, &refused);
    for (const std::string& r : refused) std::cerr << "sar: warning: " << r << "\n";
    return camera;
  }

  // Shows an image fullscreen and returns what the window shows then: its framebuffer as drawn,
  // at the monitor's size, read just before the swap that puts it on the screen.
  static Image ShowOnWindow(gfx::Platform& window, gfx::RenderTarget& frame, const Image& image) {
    window.MakeCurrent();
    int fw = 0, fh = 0;
    window.FramebufferSize(&fw, &fh);
    frame.Upload(image);
    frame.BlitToWindow(fw, fh);
    Image shown = window.ReadWindow();
    window.SwapBuffers();
    window.PollEvents();
    return shown;
  }

  void CaptureReal(const rig::Rig& rig, const std::vector<Image>& all, calib::CaptureInfo* info) {
    auto camera = OpenRealCamera(rig);
    auto platform = devices::OpenProjectorWindow(rig, "sar calibrate");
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
    if (calibration_.empty()) {  // what the runtime believes: the rig's calibration, the twin's when `auto`
      const rig::Rig named = rig::LoadRig(rig_);
      if (named.calibration.empty())
        throw InputError({named.source, 0, 0, "calibration"}, "the rig names no calibration file; give one");
      if (named.calibration == "auto") devices::LoadCalibratedRig(rig_);  // made on first use
      calibration_ = named.calibration == "auto" ? devices::TwinCalibrationPath(named) : named.calibration;
      std::cout << "validating " << calibration_ << "\n";
    }
    const DeviceCalibration camera = LoadDeviceCalibration(calibration_, "camera");
    const DeviceCalibration projector = LoadDeviceCalibration(calibration_, "projector");
    rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig(rig_));
    if (rig.camera.driver == "sim") rig.camera.exposure = 1.0;  // as for calibration: white below saturation
    const rig::Chessboard& b = rig.scene.chessboard;
    const calib::BoardSpec board{b.inner_cols, b.inner_rows, b.square_m};
    const std::vector<calib::BoardPlacement> plan = calib::VolumePlan(camera, projector, board, heights_, grid_);
    const Eigen::Vector3d centre((b.inner_cols - 1) * b.square_m / 2, (b.inner_rows - 1) * b.square_m / 2, 0);
    const auto pose_of = [&](const calib::BoardPlacement& p) {  // where the twin lays the board
      return Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(p.centre_m.x(), p.centre_m.y(), p.height_m) - centre);
    };
    std::cout << "validating at " << plan.size() << " board places (" << grid_ << " x " << grid_ << " at "
              << heights_.size() << " heights)\n";
    // The twin places the board and renders the camera; a real rig asks for each place and shows
    // each image fullscreen on the projector's monitor.
    std::unique_ptr<gfx::Platform> platform;
    std::unique_ptr<sim::Simulator> sim;
    std::unique_ptr<FrameSource> source;
    std::unique_ptr<gfx::RenderTarget> shown_on;
    std::function<bool(size_t)> place;
    std::function<Image(const Image&)> capture;
    uint64_t frame_index = 0;
    int fw = 0, fh = 0;
    if (rig.camera.driver == "sim") {
      platform = gfx::CreatePlatform();
      sim = std::make_unique<sim::Simulator>(rig, *platform);
      place = [&](size_t i) {
        sim->SetChessboardPose(pose_of(plan[i]));
        Progress("validating", i, plan.size());
        return true;
      };
      capture = [&](const Image& shown) { return sim->RenderCamera(shown, 0.0, frame_index++).frame.image; };
    } else {
      source = OpenRealCamera(rig);
      platform = devices::OpenProjectorWindow(rig, "sar calibrate validate");
      shown_on = std::make_unique<gfx::RenderTarget>(projector.intrinsics.width, projector.intrinsics.height, 1);
      platform->FramebufferSize(&fw, &fh);
      place = [&](size_t i) {
        std::cout << "place " << i + 1 << " of " << plan.size() << ": the board flat, columns along +x, the centre "
                  << "of its corners near (" << plan[i].centre_m.x() << ", " << plan[i].centre_m.y() << ") m, its face "
                  << plan[i].height_m * 100 << " cm above the bench (on blocks); Enter (q: stop here): " << std::flush;
        std::string line;
        return std::getline(std::cin, line) && line != "q";
      };
      capture = [&](const Image& shown) {
        shown_on->Upload(shown);
        shown_on->BlitToWindow(fw, fh);
        platform->SwapBuffers();
        std::this_thread::sleep_for(std::chrono::milliseconds(settle_ms_));
        source->NextColor();
        auto shot = source->NextColor();
        if (!shot) throw InputError({"", 0, 0, "camera"}, "the camera stopped delivering frames");
        return shot->image;
      };
    }
    const calib::VolumeReport v = calib::ValidateVolume(camera, projector, board, plan, *platform, place, capture);
    if (sim) Progress("validating", v.boards.size(), plan.size());
    if (v.boards.empty())
      throw InputError({"", 0, 0, "board"}, "validation: stopped before the first board was measured");
    MakeFolder(folder_, "--out");
    SavePng(folder_ + "/validation_error_maps.png", v.ErrorMaps());
    SavePng(folder_ + "/validation_heat_map.png", v.boards.front().heat_map);
    SavePng(folder_ + "/validation_projected.png", v.boards.front().projected);
    std::cout << "where the projected squares land against the white squares' centres, measured by the camera:\n"
              << v.Text();
    if (sim) TwinValidationTruth(*sim, v, pose_of);
    std::cout << "wrote " << folder_
              << "/validation_error_maps.png (per height; green 0 mm .. red 1 mm, offsets x 50)\n";
    return 0;
  }

  // On the twin, the same measurement from its truth: where the true projector's light for each
  // drawn square lands on the truly placed board; and the overlay for content at workbench
  // coordinates over the same area (sim::OverlayError).
  void TwinValidationTruth(const sim::Simulator& sim,
                           const calib::VolumeReport& v,
                           const std::function<Pose(const calib::BoardPlacement&)>& pose_of) const {
    const rig::Rig& truth = sim.rig();
    const Pose lift(Eigen::Quaterniond::Identity(), {0, 0, rig::Chessboard::kThicknessM});
    // Per plan height, then all: the truth's offsets, and the reading's distance from them.
    std::map<double, std::pair<std::vector<double>, std::vector<double>>> by_height;
    std::pair<std::vector<double>, std::vector<double>> all;
    Eigen::AlignedBox2d area;
    for (size_t i = 0; i < v.boards.size(); ++i) {
      const Pose face = pose_of(v.plan[i]) * lift;
      for (const calib::SquareCheck& c : v.boards[i].squares) {
        area.extend(c.workbench_m.head<2>());
        const auto t = sim::LightOffsetFromSquare(
            truth.projector, c.projector_px, face, truth.scene.chessboard.square_m, c.workbench_m);
        if (!t) continue;
        const Eigen::Vector3d measured =
            v.boards[i].workbench_from_board.RotationMatrix() * Eigen::Vector3d(c.offset_mm.x(), c.offset_mm.y(), 0);
        for (auto* into : {&by_height[v.plan[i].height_m], &all}) {
          into->first.push_back(t->norm() * 1000);
          into->second.push_back((*t * 1000 - measured).norm());
        }
      }
    }
    const std::ios::fmtflags flags = std::cout.flags();
    std::cout << std::fixed << std::setprecision(2)
              << "the twin's truth of the same squares (where its true projector's light lands on the truly placed "
                 "board), and the camera's reading against it:\n";
    const auto line = [](const std::string& what, const std::pair<std::vector<double>, std::vector<double>>& e) {
      const Summary t = Summarise(e.first), d = Summarise(e.second);
      std::cout << "  " << what << ": truth median " << t.median << " mm, p95 " << t.p95 << " mm, max " << t.max
                << " mm; the reading differs from it by median " << d.median << " mm, p95 " << d.p95 << " mm, max "
                << d.max << " mm\n";
    };
    for (const auto& [h, e] : by_height) {
      std::ostringstream what;
      what << std::fixed << std::setprecision(2) << std::setw(5) << h * 100 << " cm";
      line(what.str(), e);
    }
    line("all heights", all);
    rig::Rig believed = truth;
    rig::ApplyCalibration(LoadCalibrationFile(calibration_), &believed);
    std::cout << "content at workbench coordinates over the same area (the twin's truth, sim::OverlayError):\n";
    for (const sim::OverlayErrorAtHeight& h :
         sim::OverlayError(truth.projector, believed.projector, heights_, area, 0.01)) {
      std::vector<double> mm;
      for (const double e : h.error_m) mm.push_back(e * 1000);
      const Summary s = Summarise(mm);
      std::cout << "  " << std::setw(5) << h.height_m * 100 << " cm: median " << s.median << " mm, p95 " << s.p95
                << " mm, max " << s.max << " mm (" << s.count << " points)\n";
    }
    std::cout.flags(flags);
  }

  int RegisterDepth() {
    // A file that does not exist yet gets the sensor alone (the projector and camera can follow).
    CalibrationFile file =
        std::filesystem::exists(calibration_) ? LoadCalibrationFile(calibration_) : CalibrationFile{};
    rig::Rig rig = rig::LoadRig(rig_);
    const bool sim = rig.depth.driver == "sim";
    if (sim && !first_board_.empty())
      throw InputError({"", 0, 0, "--first-board"}, "the simulated rig states where its first board lies");
    if (!rig.scene.has_chessboard) {
      throw InputError({rig.source, 0, 0, "scene.chessboard"},
                       "give the calibration board (inner corners, square size) to find it in the infrared image");
    }
    std::unique_ptr<FrameSource> source;
    Pose workbench_from_board;  // default: the board's origin corner is the workbench origin
    if (sim) {
      source = devices::OpenTwinRegistrationSource(rig);
      workbench_from_board = rig::WorkbenchFromFirstBoard(rig.scene.chessboard);
    } else {
      rig.depth.correction.reset();  // the raw frames: their fixed error is what is measured here
      source = devices::OpenDepthSource(rig);
      if (!first_board_.empty()) {
        workbench_from_board = FirstBoardPose(first_board_);
      }
    }
    if (!record_.empty()) {
      source = std::make_unique<RecordingSource>(std::move(source), record_);
      SaveCalibrationFile(record_ + "/calibration.yml", rig::CalibrationOf(rig));
    }
    // A live sensor: its IR projector covered for the infrared image, uncovered for depth.
    const bool live = rig.depth.driver == "openni2";
    if (live) {
      std::cout << "cover the depth sensor's IR projector (or light the board with an IR flood light), the board "
                   "lying where the first pose had it; Enter: "
                << std::flush;
      std::string line;
      std::getline(std::cin, line);
    }
    const auto uncover = [&] {
      if (!live) return;
      std::cout << "infrared image read; uncover the IR projector, keep the bench clear but for the board; Enter: "
                << std::flush;
      std::string line;
      std::getline(std::cin, line);
    };
    const devices::TwinCalibration t =
        devices::RegisterDepthSensor(*source, rig.scene.chessboard, workbench_from_board, uncover);
    source.reset();  // a recording is complete before the calibration is written
    if (!record_.empty()) std::cout << "recorded the frames read to " << record_ << " (a replay rig's uri)\n";
    std::erase_if(file.devices, [](const DeviceCalibration& d) { return d.name == "sensor"; });
    file.devices.push_back(t.file.devices.at(0));
    SaveCalibrationFile(calibration_, file);
    std::cout << t.report << "added device 'sensor' to " << calibration_ << "\n";
    return 0;
  }

  // A source that records every frame it passes on (sar calibrate depth --record).
  class RecordingSource final : public FrameSource {
   public:
    RecordingSource(std::unique_ptr<FrameSource> source, const std::string& folder)
        : source_(std::move(source)), recorder_(folder) {}
    std::string Describe() const override { return source_->Describe(); }
    bool HasDepth() const override { return source_->HasDepth(); }
    bool HasColor() const override { return source_->HasColor(); }
    bool HasInfrared() const override { return source_->HasInfrared(); }
    std::optional<DepthFrame> NextDepth() override {
      std::optional<DepthFrame> f = source_->NextDepth();
      if (f) f->index = depth_count_++, recorder_.Write(*f);  // recorded in the order read
      return f;
    }
    std::optional<ColorFrame> NextColor() override { return source_->NextColor(); }
    std::optional<ColorFrame> NextInfrared() override {
      std::optional<ColorFrame> f = source_->NextInfrared();
      if (f) f->index = ir_count_++, recorder_.WriteInfrared(*f);
      return f;
    }

   private:
    std::unique_ptr<FrameSource> source_;
    Recorder recorder_;
    uint64_t depth_count_ = 0, ir_count_ = 0;
  };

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
  int poses_ = 8, settle_ms_ = 200, grid_ = 3;
  std::vector<double> heights_ = {0.0, 0.05, 0.10, 0.15};
  std::vector<double> first_board_;  ///< x, y (m), yaw (deg) of the first board on the bench
  std::string record_;
};

}  // namespace

std::unique_ptr<Command> AddCalibrateCommand(CLI::App& app) { return std::make_unique<CalibrateCommand>(app); }

}  // namespace sar::app
