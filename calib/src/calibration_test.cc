// Gray-code calibration on the simulated rig with noise, against the rig's truth (issue #4).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "sar/calib/calibrate.h"
#include "sar/calib/register_depth.h"
#include "sar/calib/validate.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::calib {
namespace {

class CalibrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    platform_ = gfx::CreatePlatform().release();
    rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig("sim"));
    rig.camera.exposure = 1.0;  // fixed for calibration, white below saturation
    sim_ = new sim::Simulator(rig, *platform_);
    rig_ = new rig::Rig(sim_->rig());  // the twin's truth, which the calibration must find
    patterns_ = GrayCodePatterns::For(rig.projector.intrinsics.width, rig.projector.intrinsics.height);
    const std::vector<Pose> poses = rig::CalibrationBoardPoses(rig.scene.chessboard);
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<Image> all = patterns_.All();
    for (size_t i = 0; i < std::size(poses); ++i) {
      sim_->SetChessboardPose(poses[i]);
      board_poses_.push_back(poses[i]);
      std::vector<Image> captures = sim_->RenderCameraSequence(all, 0.0, 1000 * i);
      if (i == 0) truth_ = sim_->RenderCamera(all[0], 0.0, 0);  // ground truth of the bench pose
      BoardView v;
      v.name = "pose_" + std::to_string(i);
      v.white = captures[0];
      v.decoded = DecodeGrayCode(patterns_, captures);
      // For people to look at: the board under white light and the decoded columns.
      SavePng(test::OutputDir() + "/calib_" + v.name + "_white.png", v.white);
      SavePng(test::OutputDir() + "/calib_" + v.name + "_columns.png", v.decoded.ColumnPicture(patterns_.width));
      views_.push_back(std::move(v));
    }
    std::cout << "[ figures  ] captured and decoded " << std::size(poses) << " poses x " << patterns_.Count()
              << " patterns in " << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()
              << " s\n";
  }
  static void TearDownTestSuite() {
    delete sim_;
    delete rig_;
    delete platform_;
  }

  static gfx::Platform* platform_;
  static rig::Rig* rig_;
  static sim::Simulator* sim_;
  static GrayCodePatterns patterns_;
  static std::vector<BoardView> views_;
  static std::vector<Pose> board_poses_;
  static sim::CameraShot truth_;
};
gfx::Platform* CalibrationTest::platform_ = nullptr;
rig::Rig* CalibrationTest::rig_ = nullptr;
sim::Simulator* CalibrationTest::sim_ = nullptr;
GrayCodePatterns CalibrationTest::patterns_;
std::vector<BoardView> CalibrationTest::views_;
std::vector<Pose> CalibrationTest::board_poses_;
sim::CameraShot CalibrationTest::truth_;

TEST_F(CalibrationTest, DecodesLitPixelsToTheTrueProjectorPixel) {
  const DecodedMaps& m = views_[0].decoded;
  size_t lit = 0, right = 0, decoded = 0;
  for (size_t i = 0; i < m.column.size(); ++i) {
    const float u = truth_.projector_uv[2 * i], v = truth_.projector_uv[2 * i + 1];
    if (std::isnan(u)) continue;
    ++lit;
    if (m.column[i] < 0) continue;
    ++decoded;
    right += std::abs(m.column[i] - u) <= 1.0 && std::abs(m.row[i] - v) <= 1.0;
  }
  std::cout << "[ figures  ] decoding: " << 100.0 * right / lit << " % of " << lit
            << " lit camera pixels decoded to the true projector pixel (within 1 px); " << 100.0 * decoded / lit
            << " % decoded\n";
  EXPECT_GT(lit, 200000u);
  EXPECT_GE(static_cast<double>(right) / lit, 0.99);
  // Where the camera sees no surface at all, noise must not decode to anything. (Next to a
  // surface, the camera's defocus blur brings real projector light: 2 px are left out.)
  size_t void_pixels = 0, void_decoded = 0;
  for (int y = 2; y < m.height - 2; ++y) {
    for (int x = 2; x < m.width - 2; ++x) {
      bool near_surface = false;
      for (int dy = -2; dy <= 2 && !near_surface; ++dy)
        for (int dx = -2; dx <= 2 && !near_surface; ++dx) near_surface = truth_.surface[(y + dy) * m.width + x + dx];
      if (near_surface) continue;
      ++void_pixels;
      void_decoded += m.column[y * m.width + x] >= 0;
    }
  }
  std::cout << "[ figures  ] " << void_decoded << " of " << void_pixels << " pixels without a surface decoded\n";
  EXPECT_LT(void_decoded, void_pixels / 1000);
}

TEST_F(CalibrationTest, RecoversIntrinsicsAndExtrinsics) {
  const auto t0 = std::chrono::steady_clock::now();
  ProjectorCalibrationOptions o;
  o.board = {rig_->scene.chessboard.inner_cols, rig_->scene.chessboard.inner_rows, rig_->scene.chessboard.square_m};
  const ProjectorCalibration c = CalibrateProjectorCamera(views_, patterns_.width, patterns_.height, o);
  std::cout << "[ figures  ] calibration of " << views_.size() << " poses in "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\n"
            << c.Report();
  EXPECT_EQ(c.outcome, CalibrationOutcome::kGood) << c.reason;
  const PinholeCamera& p = c.projector.intrinsics;
  const PinholeCamera& pt = rig_->projector.intrinsics;
  std::cout << "[ figures  ] projector fx " << 100 * (p.fx / pt.fx - 1) << " %, fy " << 100 * (p.fy / pt.fy - 1)
            << " %, cx " << p.cx - pt.cx << " px, cy " << p.cy - pt.cy << " px\n";
  EXPECT_NEAR(p.fx / pt.fx, 1.0, 0.003);
  EXPECT_NEAR(p.fy / pt.fy, 1.0, 0.003);
  EXPECT_NEAR(p.cx, pt.cx, 2.0);
  EXPECT_NEAR(p.cy, pt.cy, 2.0);
  const PinholeCamera& k = c.camera.intrinsics;
  const PinholeCamera& kt = rig_->camera.intrinsics;
  EXPECT_NEAR(k.fx / kt.fx, 1.0, 0.003);
  EXPECT_NEAR(k.cx, kt.cx, 2.0);
  EXPECT_NEAR(k.cy, kt.cy, 2.0);
  // Camera-projector extrinsics.
  const Pose truth = rig_->projector.workbench_from_device.Inverse() * rig_->camera.workbench_from_device;
  const double dt = TranslationError(c.projector_from_camera, truth) * 1000;
  const double dr = RotationErrorRad(c.projector_from_camera, truth) * 180 / M_PI;
  std::cout << "[ figures  ] camera-projector translation error " << dt << " mm, rotation error " << dr << " deg\n";
  EXPECT_LT(dt, 1.0);
  EXPECT_LT(dr, 0.1);
  EXPECT_LE(c.projector_rms_px, 0.3);
  EXPECT_LE(c.stereo_rms_px, 0.3);
  // The workbench frame is the first board's (canonical corners: the same frame as the
  // simulator's board frame, which lies 0.3 mm above the bench).
  const Pose board_from_workbench =
      (board_poses_[0] * Pose({Eigen::Quaterniond::Identity()}, {0, 0, 0.0003})).Inverse();
  const Pose camera_true = board_from_workbench * rig_->camera.workbench_from_device;
  const Pose projector_true = board_from_workbench * rig_->projector.workbench_from_device;
  const double cam_t = TranslationError(c.camera.workbench_from_device, camera_true) * 1000;
  const double cam_r = RotationErrorRad(c.camera.workbench_from_device, camera_true) * 180 / M_PI;
  const double proj_t = TranslationError(c.projector.workbench_from_device, projector_true) * 1000;
  const double proj_r = RotationErrorRad(c.projector.workbench_from_device, projector_true) * 180 / M_PI;
  std::cout << "[ figures  ] in the workbench frame: camera " << cam_t << " mm, " << cam_r << " deg; projector "
            << proj_t << " mm, " << proj_r << " deg\n";
  // One board view fixes the frame, so its scale (~0.1 %) shows at 1 m: 2 mm, 0.15 degrees.
  EXPECT_LT(cam_t, 2.0);
  EXPECT_LT(cam_r, 0.15);
  EXPECT_LT(proj_t, 2.0);
  EXPECT_LT(proj_r, 0.15);
  const Eigen::Vector3d up_in_camera_est = c.camera.workbench_from_device.Inverse().RotationMatrix().col(2);
  const Eigen::Vector3d up_in_camera_true = rig_->camera.workbench_from_device.RotationMatrix().transpose().col(2);
  const double normal_deg = std::acos(std::clamp(up_in_camera_est.dot(up_in_camera_true), -1.0, 1.0)) * 180 / M_PI;
  const double height_mm = (c.projector.workbench_from_device.translation().z() -
                            (rig_->projector.workbench_from_device.translation().z() - 0.0003)) *
                           1000;
  std::cout << "[ figures  ] workbench frame: normal error " << normal_deg << " deg, projector height error "
            << height_mm << " mm\n";
  EXPECT_LT(normal_deg, 0.1);
  // 0.2 % of the 1 m height: the scale of a single board view is known to about 0.1 %.
  EXPECT_LT(std::abs(height_mm), 2.0);
}

TEST_F(CalibrationTest, ValidationOverTheWorkVolumeMeasuresWhereLightLandsAsTheTruthDoes) {
  ProjectorCalibrationOptions o;
  o.board = {rig_->scene.chessboard.inner_cols, rig_->scene.chessboard.inner_rows, rig_->scene.chessboard.square_m};
  o.workbench_from_first_board = rig::WorkbenchFromFirstBoard(rig_->scene.chessboard);
  const ProjectorCalibration c = CalibrateProjectorCamera(views_, patterns_.width, patterns_.height, o);
  // The board flat at 2 x 2 places at each height from the bench to 15 cm.
  const std::vector<double> heights = {0.0, 0.05, 0.10, 0.15};
  const std::vector<BoardPlacement> plan = VolumePlan(c.camera, c.projector, o.board, heights, 2);
  ASSERT_EQ(plan.size(), 16u);
  const rig::Chessboard& b = rig_->scene.chessboard;
  const Eigen::Vector3d c_board((b.inner_cols - 1) * b.square_m / 2, (b.inner_rows - 1) * b.square_m / 2, 0);
  const auto pose_of = [&](const BoardPlacement& p) {
    return Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(p.centre_m.x(), p.centre_m.y(), p.height_m) - c_board);
  };
  Eigen::AlignedBox2d spread;
  for (const BoardPlacement& p : plan) spread.extend(p.centre_m);
  std::cout << "[ figures  ] board centres span " << spread.sizes().x() << " x " << spread.sizes().y() << " m\n";
  EXPECT_GT(spread.sizes().x(), 0.3);  // the plan covers the bench, not one spot
  EXPECT_GT(spread.sizes().y(), 0.15);
  uint64_t frame = 50000;
  const auto capture = [&](const Image& shown) { return sim_->RenderCamera(shown, 0.0, frame++).frame.image; };
  const VolumeReport v = ValidateVolume(
      c.camera,
      c.projector,
      o.board,
      plan,
      *platform_,
      [&](size_t i) {
        sim_->SetChessboardPose(pose_of(plan[i]));
        return true;
      },
      capture);
  ASSERT_EQ(v.boards.size(), plan.size());
  SavePng(test::OutputDir() + "/validation_error_maps.png", v.ErrorMaps());
  SavePng(test::OutputDir() + "/validation_heat_map.png", v.boards.front().heat_map);
  std::cout << "[ figures  ] closed-loop validation over the work volume:\n" << v.Text();
  // The truth of the same measurement, from the twin: where the true projector's light for each
  // drawn square lands on the truly placed board (not through the camera or the calibration).
  const Pose lift(Eigen::Quaterniond::Identity(), {0, 0, rig::Chessboard::kThicknessM});
  std::vector<double> truth_mm, disagreement_mm;
  for (size_t i = 0; i < v.boards.size(); ++i) {
    EXPECT_NEAR(v.boards[i].height_m, plan[i].height_m + rig::Chessboard::kThicknessM, 0.002) << "board " << i;
    for (const SquareCheck& k : v.boards[i].squares) {
      const auto t = sim::LightOffsetFromSquare(
          rig_->projector, k.projector_px, pose_of(plan[i]) * lift, b.square_m, k.workbench_m);
      ASSERT_TRUE(t.has_value());
      const Eigen::Vector3d measured =
          v.boards[i].workbench_from_board.RotationMatrix() * Eigen::Vector3d(k.offset_mm.x(), k.offset_mm.y(), 0);
      truth_mm.push_back(t->norm() * 1000);
      disagreement_mm.push_back((*t * 1000 - measured).norm());
    }
  }
  const Summary t = Summarise(truth_mm), d = Summarise(disagreement_mm);
  std::cout << "[ figures  ] truth of the same squares: median " << t.median << " mm, p95 " << t.p95 << " mm, max "
            << t.max << " mm; measurement minus truth: median " << d.median << " mm, p95 " << d.p95 << " mm, max "
            << d.max << " mm\n";
  for (const HeightFigures& h : v.heights) {
    EXPECT_EQ(h.boards, 4);
    EXPECT_LE(h.error_mm.p95, 1.0) << h.height_m;  // the realistic twin's target
  }
  EXPECT_LE(t.p95, 1.0);
  EXPECT_LE(d.p95, 0.2);  // the measurement agrees with the truth
  // The measurement can fail: a projector principal point 5 px off moves the squares by mm.
  DeviceCalibration off = c.projector;
  off.intrinsics.cy += 5;
  sim_->SetChessboardPose(pose_of(plan[5]));
  const ValidationReport bad = ValidateCalibration(c.camera, off, o.board, *platform_, capture);
  std::cout << "[ figures  ] with cy 5 px off: RMS " << bad.rms_mm << " mm\n";
  EXPECT_GT(bad.rms_mm, 1.0);
}

TEST_F(CalibrationTest, DepthSensorRegistersToTheWorkbench) {
  sim_->SetChessboardPose(board_poses_[0]);  // the workbench pose: flat on the bench
  const Image ir = sim_->RenderDepthInfrared(0.0, 0);
  const DepthFrame depth = sim_->RenderDepth(0.0, 0);
  const BoardSpec board{
      rig_->scene.chessboard.inner_cols, rig_->scene.chessboard.inner_rows, rig_->scene.chessboard.square_m};
  const DepthRegistration reg = RegisterDepthSensor(ir, depth, board);
  const Pose board_from_workbench =
      (board_poses_[0] * Pose({Eigen::Quaterniond::Identity()}, {0, 0, 0.0003})).Inverse();
  const Pose truth = board_from_workbench * rig_->depth.workbench_from_device;
  auto report = [&](const char* what, const Pose& p) {
    const double t = TranslationError(p, truth) * 1000, r = RotationErrorRad(p, truth) * 180 / M_PI;
    const double dz = (p.translation().z() - truth.translation().z()) * 1000;
    std::cout << "[ figures  ] depth sensor, " << what << ": " << t << " mm (height " << dz << " mm), " << r
              << " deg\n";
    return std::pair{t, r};
  };
  const auto [t, r] = report("from the IR corners", reg.workbench_from_sensor);
  std::cout << "[ figures  ] depth plane check: " << reg.plane_points << " readings, " << reg.plane_rms_mm
            << " mm RMS, " << reg.plane_angle_deg << " deg and " << reg.plane_offset_mm << " mm from the IR pose\n";
  EXPECT_LT(t, 3.0);
  EXPECT_LT(r, 0.3);
  EXPECT_GT(reg.plane_points, 5000);
  // A structured-light sensor's depth disagrees with its IR pose by its fixed error; once that is
  // measured (on other frames) and removed, they agree (the structured-light twin's read 0.85 deg
  // and 2.8 mm before).
  std::vector<DepthFrame> frames;
  for (int i = 0; i < 30; ++i) frames.push_back(sim_->RenderDepth(i / 30.0, 1 + static_cast<uint64_t>(i)));
  const DepthCorrectionFit fit = FitDepthCorrection(
      frames, board_poses_[0] * Pose({Eigen::Quaterniond::Identity()}, {0, 0, 0.0003}) * reg.workbench_from_sensor);
  DepthFrame corrected = sim_->RenderDepth(0.0, 100);
  fit.correction.Apply(&corrected.depth_mm, corrected.width, corrected.height);
  const DepthRegistration after = RegisterDepthSensor(ir, corrected, board);
  std::cout << "[ figures  ] depth plane check after the depth correction: " << after.plane_angle_deg << " deg and "
            << after.plane_offset_mm << " mm from the IR pose\n";
  EXPECT_TRUE(after.Consistent());
}

TEST_F(CalibrationTest, TooFewPosesOrNoBoardAreClearErrors) {
  std::vector<BoardView> two(views_.begin(), views_.begin() + 2);
  EXPECT_THROW(CalibrateProjectorCamera(two, patterns_.width, patterns_.height), InputError);
  std::vector<BoardView> no_board(views_.begin(), views_.begin() + 3);
  no_board[1].white = Image(no_board[1].white.width, no_board[1].white.height);  // black: no board
  try {
    CalibrateProjectorCamera(no_board, patterns_.width, patterns_.height);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pose_1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos) << e.what();
  }
}

// The structured-light twin's fixed depth error (its warp), measured by sar calibrate depth's fit
// on the bench and removed from frames it never saw: against the same twin's exact depth (the ideal
// profile), with the board lying flat and then tilted up off the bench (depths the fit had no data at).
TEST(DepthCorrection, RemovesTheStructuredLightSensorsFixedError) {
  auto platform = gfx::CreatePlatform();
  rig::Rig rig = rig::WithOnlyTheBoard(rig::LoadRig("sim"));
  ASSERT_TRUE(rig.depth.ApplyProfile("structured_light"));
  rig::Rig exact = rig;
  ASSERT_TRUE(exact.depth.ApplyProfile("ideal"));
  sim::Simulator sim(rig, *platform);
  sim::Simulator truth(exact, *platform);
  const rig::Chessboard& b = rig.scene.chessboard;
  const std::vector<Pose> poses = rig::CalibrationBoardPoses(b);
  sim.SetChessboardPose(poses[0]);
  const DepthRegistration reg = RegisterDepthSensor(
      sim.RenderDepthInfrared(0.0, 0), sim.RenderDepth(0.0, 0), BoardSpec{b.inner_cols, b.inner_rows, b.square_m});
  std::vector<DepthFrame> frames;
  for (int i = 0; i < 30; ++i) frames.push_back(sim.RenderDepth(i / 30.0, 1 + static_cast<uint64_t>(i)));
  const DepthCorrectionFit fit =
      FitDepthCorrection(frames, rig::WorkbenchFromFirstBoard(b) * reg.workbench_from_sensor);
  std::cout << "[ figures  ] depth correction fit: " << fit.pixels << " bench pixels (" << 100 * fit.image_fraction
            << " %), " << fit.before_rms_mm << " mm RMS before, " << fit.after_rms_mm << " mm after (max "
            << fit.after_max_mm << " mm)\n";
  EXPECT_GT(fit.image_fraction, 0.5);

  // The fixed error: the mean over 12 held-out frames of reading minus truth, in 20 px blocks: on
  // the bench, then on the board held 18 cm up and tilted 25 degrees (only where it is).
  truth.SetChessboardPose(poses[0]);
  const DepthFrame bench = truth.RenderDepth(0.0, 0);
  for (const size_t pose : {size_t{0}, poses.size() - 1}) {
    sim.SetChessboardPose(poses[pose]);
    truth.SetChessboardPose(poses[pose]);
    const DepthFrame exact_frame = truth.RenderDepth(0.0, 0);
    const bool raised = pose != 0;
    const int w = exact_frame.width, h = exact_frame.height, bw = w / 20, bh = h / 20;
    std::vector<double> raw_sum(bw * bh), fixed_sum(bw * bh);
    std::vector<int> n(bw * bh);
    for (int k = 0; k < 12; ++k) {
      const DepthFrame raw = sim.RenderDepth(0.0, 500 + static_cast<uint64_t>(k));
      DepthFrame fixed = raw;
      fit.correction.Apply(&fixed.depth_mm, w, h);
      for (int y = 0; y < bh * 20; ++y) {
        for (int x = 0; x < bw * 20; ++x) {
          const double z = exact_frame.at(x, y), r = raw.at(x, y), f = fixed.at(x, y);
          if (z == 0 || r == 0 || std::abs(r - z) > 30) continue;  // no reading, or across an edge
          if (raised && !(bench.at(x, y) > z + 50)) continue;      // not on the raised board
          const int i = (y / 20) * bw + x / 20;
          raw_sum[i] += r - z, fixed_sum[i] += f - z, ++n[i];
        }
      }
    }
    double raw2 = 0, fixed2 = 0;
    int blocks = 0;
    for (int i = 0; i < bw * bh; ++i) {
      if (n[i] < 12 * 150) continue;
      raw2 += std::pow(raw_sum[i] / n[i], 2), fixed2 += std::pow(fixed_sum[i] / n[i], 2), ++blocks;
    }
    const double raw_rms = std::sqrt(raw2 / blocks), fixed_rms = std::sqrt(fixed2 / blocks);
    std::cout << "[ figures  ] fixed depth error, " << (raised ? "on the raised board" : "on the bench") << ", "
              << blocks << " blocks of 20 px: " << raw_rms << " mm RMS uncorrected, " << fixed_rms << " mm corrected\n";
    EXPECT_GT(blocks, raised ? 20 : 200);
    EXPECT_GT(raw_rms, 2.0);  // the warp is there to remove
    EXPECT_LT(fixed_rms, 0.35 * raw_rms);
    EXPECT_LT(fixed_rms, 1.0);
  }
}

}  // namespace
}  // namespace sar::calib
