// The device factory: each driver of the rig file opens the source it names, a reopened
// simulated sensor goes on where the last one stopped, and a device that is not there is an
// InputError that names the rig's key.
#include "sar/devices/devices.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>

#include "sar/core/error.h"
#include "sar/core/stats.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::devices {
namespace {

TEST(Devices, SimDepthSourceDeliversTheSensorsFramesAndGoesOnAfterAReopen) {
  const rig::Rig rig = rig::LoadRig("sim");
  auto first = OpenDepthSource(rig);
  EXPECT_TRUE(first->HasDepth());
  EXPECT_FALSE(first->HasColor());
  const auto a = first->NextDepth();
  const auto b = first->NextDepth();
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->width, rig.depth.intrinsics.width);
  EXPECT_EQ(a->height, rig.depth.intrinsics.height);
  EXPECT_EQ(b->index, 1u);
  EXPECT_NEAR(b->timestamp_s, 1.0 / rig.depth.fps, 1e-12);
  int readings = 0;
  for (uint16_t z : a->depth_mm) readings += z > 0;
  EXPECT_GT(readings, a->width * a->height / 2) << "the bench fills most of the view";

  DepthSourceOptions o;
  o.first_frame = 2;
  auto again = OpenDepthSource(rig, o);
  const auto c = again->NextDepth();
  ASSERT_TRUE(c);
  EXPECT_EQ(c->index, 2u);
  EXPECT_NEAR(c->timestamp_s, 2.0 / rig.depth.fps, 1e-12);
}

TEST(Devices, ReplayDriverReadsTheRecordingTheRigNames) {
  const std::string folder = test::OutputDir() + "/devices_recording";
  std::filesystem::remove_all(folder);
  rig::Rig rig = rig::LoadRig("sim");
  DepthFrame recorded;
  {
    auto sim = OpenDepthSource(rig);
    recorded = *sim->NextDepth();
    Recorder r(folder);
    r.Write(recorded);
  }
  rig.depth.driver = "replay";
  rig.depth.uri = folder;
  auto replay = OpenDepthSource(rig);
  const auto f = replay->NextDepth();
  ASSERT_TRUE(f);
  EXPECT_EQ(f->depth_mm, recorded.depth_mm);
  EXPECT_FALSE(replay->NextDepth()) << "a replay ends";
}

TEST(Devices, AMissingDeviceOrAnUnknownDriverIsAnInputError) {
  rig::Rig rig = rig::LoadRig("sim");
  rig.depth.driver = "replay";
  rig.depth.uri = test::OutputDir() + "/no_recording_here";
  EXPECT_THROW(OpenDepthSource(rig), InputError);
  rig.depth.driver = "kinect9";
  try {
    OpenDepthSource(rig);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().key, "depth.driver");
    EXPECT_NE(std::string(e.what()).find("kinect9"), std::string::npos);
  }
  rig.camera.driver = "webcam";
  EXPECT_THROW(OpenCameraSource(rig), InputError);
}

TEST(Devices, TheBenchCameraIsTheTwinsOnASimulatedRigOnly) {
  rig::Rig rig = rig::LoadRig("sim");
  auto platform = gfx::CreatePlatform();
  auto camera = OpenBenchCamera(rig, *platform, {});
  ASSERT_TRUE(camera);
  const Image dark = camera->Capture({}, 0.0, 0);
  EXPECT_EQ(dark.width, rig.camera.intrinsics.width);
  Image white(rig.projector.intrinsics.width, rig.projector.intrinsics.height);
  std::fill(white.rgba.begin(), white.rgba.end(), uint8_t{255});
  const Image lit = camera->Capture(white, 0.0, 0);
  double dark_sum = 0, lit_sum = 0;
  for (size_t i = 0; i < dark.rgba.size(); i += 4) dark_sum += dark.rgba[i], lit_sum += lit.rgba[i];
  EXPECT_GT(lit_sum, 1.5 * dark_sum) << "the projector's light reaches the camera";
  rig.camera.driver = "opencv";
  EXPECT_EQ(OpenBenchCamera(rig, *platform, {}), nullptr);
}

// docs/rig.md, "Truth and belief": the twin's devices are not where the rig file draws them, the
// runtime believes the twin's calibration, and that belief puts the projector's light where it
// is meant to land over the whole work volume.
TEST(Devices, TheRuntimeBelievesTheTwinsCalibrationNotItsTruth) {
  const rig::Rig drawn = rig::LoadRig("sim");
  const rig::Rig belief = LoadCalibratedRig("sim");
  EXPECT_TRUE(belief.calibrated);
  const rig::Rig truth = sim::TwinTruth(belief);
  const rig::Rig again = sim::TwinTruth(drawn);
  EXPECT_EQ(truth.projector.workbench_from_device.Matrix(), again.projector.workbench_from_device.Matrix())
      << "the truth is the design moved by the seed's tolerances, whatever the belief";
  // Each device moved, within its tolerances.
  const rig::Mounting& m = drawn.scene.mounting;
  const auto moved = [&](const rig::DeviceModel& design, const Pose& t) {
    const Eigen::Vector3d d = t.translation() - design.workbench_from_device.translation();
    EXPECT_LE(d.cwiseAbs().maxCoeff(), m.translation_m + 1e-12);
    EXPECT_LE(RotationErrorRad(t, design.workbench_from_device), std::sqrt(3.0) * m.rotation_deg * M_PI / 180 + 1e-12);
    return d.norm();
  };
  EXPECT_GT(moved(drawn.scene.design.projector, truth.projector.workbench_from_device), 0.001);
  EXPECT_GT(moved(drawn.scene.design.camera, truth.camera.workbench_from_device), 0.001);
  EXPECT_GT(moved(drawn.scene.design.depth, truth.depth.workbench_from_device), 0.001);
  EXPECT_NE(truth.projector.intrinsics.fx, drawn.projector.intrinsics.fx);
  EXPECT_LE(std::abs(truth.projector.intrinsics.fx / drawn.projector.intrinsics.fx - 1), m.focal_fraction + 1e-12);

  // Where the projector's light lands against where the runtime means it, from the bench to
  // 15 cm above it over the projected area (ground truth, analytic).
  const std::vector<double> heights = {0.0, 0.05, 0.10, 0.15};
  const Eigen::AlignedBox2d area(Eigen::Vector2d(-0.35, 0.0), Eigen::Vector2d(0.35, 0.45));
  const auto summarise = [&](const rig::Rig& believed) {
    std::vector<double> all;
    for (const sim::OverlayErrorAtHeight& h :
         sim::OverlayError(truth.projector, believed.projector, heights, area, 0.01))
      for (const double e : h.error_m) all.push_back(e * 1000);
    EXPECT_GT(all.size(), 4 * 2000u) << "the projector reaches most of the area";
    return Summarise(all);
  };
  const Summary naive = summarise(drawn), calibrated = summarise(belief);
  std::cout << "[ figures  ] overlay over the work volume (0-15 cm, " << calibrated.count
            << " points): believing the rig file median " << naive.median << " mm, p95 " << naive.p95
            << " mm; believing the calibration median " << calibrated.median << " mm, p95 " << calibrated.p95
            << " mm, max " << calibrated.max << " mm\n";
  EXPECT_GT(naive.p95, 2.0) << "the mounting tolerances must matter, or the twin is too kind";
  EXPECT_LE(calibrated.p95, 0.5);  // issue #10's target on the twin
  EXPECT_LE(calibrated.max, 1.0);

  // The depth sensor: its registration lands within a millimetre of the truth.
  EXPECT_LT(TranslationError(belief.depth.workbench_from_device, truth.depth.workbench_from_device), 0.0015);
  EXPECT_LT(RotationErrorRad(belief.depth.workbench_from_device, truth.depth.workbench_from_device) * 180 / M_PI, 0.1);
}

// The live path of `sar calibrate depth` (issue #14): the twin's infrared and depth frames,
// recorded and replayed as a real sensor's would be, register the sensor where the twin truly
// has it, and exactly where registering the twin directly does.
TEST(Devices, TheDepthSensorIsRegisteredFromAReplayOfItsInfraredAndDepth) {
  const rig::Rig rig = rig::LoadRig("sim");
  const std::string dir = test::OutputDir() + "/depth_registration_replay";
  std::filesystem::remove_all(dir);
  {
    std::unique_ptr<FrameSource> twin = OpenTwinRegistrationSource(rig);
    Recorder recorder(dir);
    uint64_t n = 0;
    while (auto ir = twin->NextInfrared()) ir->index = n++, recorder.WriteInfrared(*ir);
    n = 0;
    while (auto d = twin->NextDepth()) d->index = n++, recorder.Write(*d);
    EXPECT_EQ(n, 32u);
  }
  std::unique_ptr<FrameSource> replay = OpenReplay(dir);
  ASSERT_TRUE(replay->HasInfrared());
  const TwinCalibration from_replay =
      RegisterDepthSensor(*replay, rig.scene.chessboard, rig::WorkbenchFromFirstBoard(rig.scene.chessboard));
  const DeviceCalibration& sensor = from_replay.file.devices.at(0);
  const rig::Rig truth = sim::TwinTruth(rig);
  const double mm = TranslationError(sensor.workbench_from_device, truth.depth.workbench_from_device) * 1000;
  const double deg = RotationErrorRad(sensor.workbench_from_device, truth.depth.workbench_from_device) * 180 / M_PI;
  std::cout << "[ figures  ] depth sensor registered from a replay: " << mm << " mm, " << deg
            << " deg from the twin's truth\n"
            << from_replay.report;
  EXPECT_LT(mm, 2.0);
  EXPECT_LT(deg, 0.2);
  // The replay is bit-exact, so the result is the twin's own.
  const TwinCalibration direct = RegisterTwinDepthSensor(rig);
  EXPECT_EQ(sensor.workbench_from_device.Matrix(), direct.file.devices.at(0).workbench_from_device.Matrix());
  // A replay without infrared frames is refused with the reason.
  const std::string no_ir = test::OutputDir() + "/depth_registration_no_ir";
  std::filesystem::remove_all(no_ir);
  {
    std::unique_ptr<FrameSource> twin = OpenTwinRegistrationSource(rig);
    Recorder recorder(no_ir);
    while (auto d = twin->NextDepth()) recorder.Write(*d);
  }
  std::unique_ptr<FrameSource> depth_only = OpenReplay(no_ir);
  try {
    RegisterDepthSensor(*depth_only, rig.scene.chessboard, Pose());
    ADD_FAILURE() << "registered without an infrared image";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("gives no infrared image"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace sar::devices
