#include "sar/rig/rig.h"

#include <gtest/gtest.h>

#include <fstream>

#include "sar/core/error.h"
#include "sar/rig/starter.h"
#include "test_support.h"

namespace sar::rig {
namespace {

TEST(Rig, DefaultRigLoads) {
  const Rig rig = LoadRig("sim");
  EXPECT_EQ(rig.projector.intrinsics.width, 1280);
  EXPECT_NEAR(rig.projector.intrinsics.cy, 786.2, 1e-9);  // from content/demo/projector.yml
  EXPECT_EQ(rig.camera.intrinsics.width, 1280);
  EXPECT_EQ(rig.depth.intrinsics.width, 640);
  EXPECT_TRUE(rig.scene.has_chessboard);
  EXPECT_EQ(rig.scene.chessboard.inner_cols, 9);
  // The housing on its fixture, and the parts the demo puts on it in their two bins.
  ASSERT_EQ(rig.scene.parts.size(), 4u);
  EXPECT_EQ(rig.scene.parts[0].name, "housing");
  EXPECT_TRUE(rig.scene.parts[0].in_bin.empty());
  EXPECT_EQ(rig.scene.parts[1].in_bin, "left");
  EXPECT_EQ(rig.scene.parts[3].in_bin, "right");
  ASSERT_EQ(rig.scene.bins.size(), 2u);
  EXPECT_NEAR(rig.depth.AxialSigma(1.0), 0.0012 + 0.0019 * 0.36, 1e-12);
  // look_at: the camera's optical axis passes through its target.
  const Eigen::Vector3d axis = rig.camera.workbench_from_device.RotationMatrix().col(2);
  const Eigen::Vector3d to_target = Eigen::Vector3d(0, 0.18, 0) - rig.camera.workbench_from_device.translation();
  EXPECT_NEAR(axis.dot(to_target.normalized()), 1.0, 1e-12);
}

TEST(Rig, FingertipInterpolates) {
  SimScene s;
  s.hand = {{0.0, {0, 0, 0.2}}, {2.0, {0.2, 0, 0}}};
  Eigen::Vector3d tip;
  ASSERT_TRUE(s.FingertipAt(1.0, &tip));
  EXPECT_NEAR(tip.x(), 0.1, 1e-12);
  ASSERT_TRUE(s.FingertipAt(5.0, &tip));
  EXPECT_NEAR(tip.x(), 0.2, 1e-12);
  s.hand.clear();
  EXPECT_FALSE(s.FingertipAt(1.0, &tip));
}

std::string WriteRig(const std::string& name, const std::string& body) {
  const std::string path = test::OutputDir() + "/" + name;
  std::ofstream(path) << body;
  return path;
}

const char* kDevices = R"(
projector: {width: 1024, height: 768, fx: 1400, fy: 1400, cx: 512, cy: 760, look_at: {eye: [0, -0.4, 1], target: [0, 0, 0]}}
camera: {width: 640, height: 480, fx: 700, fy: 700, cx: 320, cy: 240, look_at: {eye: [0.1, -0.4, 1], target: [0, 0, 0]}}
depth: {width: 640, height: 480, fx: 580, fy: 580, cx: 319.5, cy: 239.5, look_at: {eye: [0, -0.2, 1], target: [0, 0, 0]}}
)";

InputError Expect(const std::string& path) {
  try {
    LoadRig(path);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << path;
  return InputError({}, "");
}

TEST(Rig, ErrorsNameFileLineAndKey) {
  EXPECT_NO_THROW(LoadRig(WriteRig("r0.yaml", std::string("version: 1\n") + kDevices)));
  auto e = Expect(WriteRig("r1.yaml", std::string("version: 1\n") + kDevices + "scene: {ambiant: 0.2}\n"));
  EXPECT_EQ(e.where().key, "scene.ambiant");
  EXPECT_NE(std::string(e.what()).find("did you mean 'ambient'"), std::string::npos);
  e = Expect(WriteRig(
      "r2.yaml", std::string("version: 1\n") + kDevices + "scene:\n  parts:\n    - {name: p, mesh: missing.glb}\n"));
  EXPECT_EQ(e.where().key, "scene.parts[0].mesh");
  EXPECT_EQ(e.where().line, 8);
  e = Expect(WriteRig("r3.yaml", "version: 1\nprojector: {driver: laser}\n"));
  EXPECT_EQ(e.where().key, "projector.driver");
  e = Expect(WriteRig("r4.yaml", "version: 1\nprojector: {calibration: nowhere.yml}\n"));
  EXPECT_NE(std::string(e.what()).find("nowhere.yml"), std::string::npos);
  e = Expect(
      WriteRig("r5.yaml",
               std::string("version: 1\n") + kDevices +
                   "scene: {hand: {keyframes: [{t_s: 2, fingertip: [0,0,0]}, {t_s: 1, fingertip: [0,0,0]}]}}\n"));
  EXPECT_NE(std::string(e.what()).find("time order"), std::string::npos);
  e = Expect(WriteRig("r6.yaml",
                      "version: 1\nprojector: {width: 10, height: 10, fx: -1, fy: 1, cx: 0, cy: 0, look_at: {eye: "
                      "[0,0,1], target: [0,0,0]}}\n"));
  EXPECT_EQ(e.where().key, "projector");
  EXPECT_NE(std::string(e.what()).find("focal"), std::string::npos);
  e = Expect(WriteRig("r7.yaml",
                      std::string("version: 1\n") + kDevices + "scene:\n  parts:\n    - {name: p, mesh: " +
                          test::SourceDir() + "/content/demo/gearbox_housing.glb, specular: 1.5}\n"));
  EXPECT_EQ(e.where().key, "scene.parts[0].specular");
}

TEST(Rig, BinsAndPartsThatStartInThem) {
  const std::string housing = test::SourceDir() + "/content/demo/gearbox_housing.glb";
  const std::string bins =
      "scene:\n  bins:\n    - {name: left, workbench_from_bin: {translation: [-0.3, 0.05, 0]}, size_mm: [120, 90, "
      "35], wall_mm: 3}\n    - {name: right, workbench_from_bin: {translation: [0.3, 0.05, 0]}}\n";
  const Rig rig = LoadRig(WriteRig("b0.yaml",
                                   std::string("version: 1\n") + kDevices + bins +
                                       "  parts:\n    - {name: h, mesh: " + housing + ", in_bin: left}\n"));
  ASSERT_EQ(rig.scene.bins.size(), 2u);
  EXPECT_EQ(rig.scene.bins[0].name, "left");
  EXPECT_NEAR(rig.scene.bins[0].size_m.z(), 0.035, 1e-12);
  EXPECT_NEAR(rig.scene.bins[0].wall_m, 0.003, 1e-12);
  EXPECT_NEAR(rig.scene.bins[1].size_m.x(), 0.14, 1e-12) << "the default size";
  EXPECT_EQ(rig.scene.parts[0].in_bin, "left");
  EXPECT_TRUE(WithOnlyTheBoard(rig).scene.bins.empty());
  auto e = Expect(WriteRig("b1.yaml",
                           std::string("version: 1\n") + kDevices + bins +
                               "  parts:\n    - {name: h, mesh: " + housing + ", in_bin: middle}\n"));
  EXPECT_EQ(e.where().key, "scene.parts[0].in_bin");
  EXPECT_NE(std::string(e.what()).find("no bin named 'middle'"), std::string::npos);
  e = Expect(
      WriteRig("b2.yaml",
               std::string("version: 1\n") + kDevices +
                   "scene:\n  bins:\n    - {name: a, workbench_from_bin: {translation: [0, 0, 0]}, wall_mm: 80}\n"));
  EXPECT_EQ(e.where().key, "scene.bins[0].wall_mm");
  e = Expect(WriteRig("b3.yaml",
                      std::string("version: 1\n") + kDevices + bins + "  parts:\n    - {name: h, mesh: " + housing +
                          "}\n    - {name: h, mesh: " + housing + "}\n"));
  EXPECT_EQ(e.where().key, "scene.parts[1].name");
}

TEST(Rig, ADepthProfileSetsItsKeysAndLaterKeysOverrideIt) {
  const char* devices = R"(
projector: {width: 1024, height: 768, fx: 1400, fy: 1400, cx: 512, cy: 760, look_at: {eye: [0, -0.4, 1], target: [0, 0, 0]}}
camera: {width: 640, height: 480, fx: 700, fy: 700, cx: 320, cy: 240, look_at: {eye: [0.1, -0.4, 1], target: [0, 0, 0]}}
)";
  const std::string depth =
      "depth: {width: 640, height: 480, fx: 580, fy: 580, cx: 319.5, cy: 239.5, look_at: {eye: [0, -0.2, 1], "
      "target: [0, 0, 0]}, ";
  const Rig sl = LoadRig(WriteRig(
      "p0.yaml",
      std::string("version: 1\n") + devices + depth + "profile: structured_light, mixed_pixel_fraction: 0.1}\n"));
  EXPECT_EQ(sl.depth.profile, "structured_light");
  EXPECT_EQ(sl.depth.correlation_px, 9);
  EXPECT_TRUE(sl.depth.ir_shadow);
  EXPECT_DOUBLE_EQ(sl.depth.warp_m_at_1m, 0.003);
  EXPECT_DOUBLE_EQ(sl.depth.mixed_pixel_fraction, 0.1);  // the key written after the profile
  const Rig ideal = LoadRig(WriteRig("p1.yaml", std::string("version: 1\n") + devices + depth + "profile: ideal}\n"));
  EXPECT_EQ(ideal.depth.AxialSigma(1.5), 0.0);
  EXPECT_EQ(ideal.depth.disparity_step_px, 0.0);
  const Rig tof = LoadRig(WriteRig("p4.yaml", std::string("version: 1\n") + devices + depth + "profile: tof}\n"));
  EXPECT_EQ(tof.depth.disparity_step_px, 0.0);
  EXPECT_EQ(tof.depth.AxialSigma(1.5), 0.0);  // its noise follows the light returned instead
  EXPECT_GT(tof.depth.tof_noise_m, 0.0);
  EXPECT_GT(tof.depth.multipath, 0.0);
  EXPECT_FALSE(tof.depth.ir_shadow);
  const Rig plain = LoadRig(WriteRig("p5.yaml", std::string("version: 1\n") + devices + depth + "fps: 30}\n"));
  EXPECT_EQ(plain.depth.profile, "basic");  // without the key
  EXPECT_FALSE(plain.depth.ir_shadow);
  const Rig twin = LoadRig("sim");  // the default twin is the realistic one
  EXPECT_EQ(twin.depth.profile, "structured_light");
  EXPECT_TRUE(twin.depth.ir_shadow);
  auto e = Expect(WriteRig("p2.yaml", std::string("version: 1\n") + devices + depth + "profile: structured_lite}\n"));
  EXPECT_EQ(e.where().key, "depth.profile");
  EXPECT_NE(std::string(e.what()).find("structured_light"), std::string::npos) << e.what();  // the choices
  e = Expect(WriteRig("p3.yaml", std::string("version: 1\n") + devices + depth + "correlated_fraction: 1.5}\n"));
  EXPECT_EQ(e.where().key, "depth.correlated_fraction");
}

TEST(Rig, CalibrationAndTwinKeys) {
  // The default twin: calibrated on first use, its devices moved by mounting tolerances.
  const Rig sim = LoadRig("sim");
  EXPECT_EQ(sim.calibration, "auto");
  EXPECT_FALSE(sim.calibrated);
  EXPECT_DOUBLE_EQ(sim.scene.mounting.translation_m, 0.005);
  EXPECT_TRUE(sim.scene.mounting.Any());
  EXPECT_LT((sim.scene.design.camera.workbench_from_device.Matrix() - sim.camera.workbench_from_device.Matrix()).norm(),
            1e-15);
  const Rig drawn = AsDrawn(sim);
  EXPECT_FALSE(drawn.scene.mounting.Any());
  EXPECT_TRUE(drawn.calibrated);
  EXPECT_TRUE(drawn.calibration.empty());

  // A calibration file gives the devices it has; the others keep the rig file's values.
  CalibrationFile file;
  DeviceCalibration projector{"projector", sim.projector.intrinsics, sim.projector.workbench_from_device, {}};
  projector.intrinsics.fx = projector.intrinsics.fy = 1234.5;
  DeviceCalibration camera{"camera", sim.camera.intrinsics, Pose(Eigen::Quaterniond::Identity(), {0.1, 0.2, 1.0}), {}};
  file.devices = {projector, camera};
  SaveCalibrationFile(test::OutputDir() + "/rig_calibration.yml", file);
  const std::string devices(kDevices);
  const Rig real = LoadRig(WriteRig("c0.yaml", "version: 1\ncalibration: rig_calibration.yml\n" + devices));
  EXPECT_TRUE(real.calibrated);
  EXPECT_DOUBLE_EQ(real.projector.intrinsics.fx, 1234.5);
  EXPECT_NEAR(real.camera.workbench_from_device.translation().y(), 0.2, 1e-12);
  EXPECT_DOUBLE_EQ(real.scene.design.projector.intrinsics.fx, 1400);  // the rig file's, kept as the design
  EXPECT_DOUBLE_EQ(real.depth.intrinsics.fx, 580);                    // not in the file: the rig file's
  const CalibrationFile back = CalibrationOf(real);
  ASSERT_NE(back.Find("sensor"), nullptr);
  EXPECT_DOUBLE_EQ(back.Find("projector")->intrinsics.fx, 1234.5);

  auto e = Expect(WriteRig("c2.yaml", "version: 1\ncalibration: nowhere.yml\n" + devices));
  EXPECT_EQ(e.where().key, "calibration");
  EXPECT_NE(std::string(e.what()).find("nowhere.yml"), std::string::npos) << e.what();
  std::string live = devices;
  live.replace(live.find("depth: {"), 8, "depth: {driver: openni2, ");
  e = Expect(WriteRig("c3.yaml", "version: 1\ncalibration: auto\n" + live));
  EXPECT_EQ(e.where().key, "calibration");  // auto is for the twin; a real rig names its file
  EXPECT_NE(std::string(e.what()).find("sar calibrate"), std::string::npos) << e.what();
  e = Expect(WriteRig("c4.yaml", "version: 1\ntwin: {mounting: {translation_mm: 5}}\n" + devices));
  EXPECT_EQ(e.where().key, "twin.mounting.translation_mm");
  e = Expect(WriteRig("c5.yaml", "version: 1\ntwin: {mounting: {focal_fraction: 0.5}}\n" + devices));
  EXPECT_EQ(e.where().key, "twin.mounting");
}

// `sar rig init`'s file loads as it is, with the devices it was given, and says what is a
// placeholder.
TEST(Rig, TheStarterRigLoadsWithTheDevicesFound) {
  StarterRig s;
  s.monitor = 2;
  s.projector_width = 1280, s.projector_height = 800;
  s.camera_index = 4;
  s.camera_width = 1920, s.camera_height = 1080;
  s.depth_uri = "1d27/0601@3/7";
  s.depth_intrinsics.fx = s.depth_intrinsics.fy = 575.8;
  s.depth_note = "found: PrimeSense PS1080\n(two lines)";
  const std::string text = StarterRigYaml(s);
  const std::string path = test::OutputDir() + "/starter_rig.yaml";
  std::ofstream(path) << text;
  const Rig rig = LoadRig(path);
  EXPECT_EQ(rig.projector.driver, "window");
  EXPECT_EQ(rig.projector.monitor, 2);
  EXPECT_EQ(rig.projector.intrinsics.width, 1280);
  EXPECT_EQ(rig.projector.intrinsics.height, 800);
  EXPECT_EQ(rig.camera.driver, "opencv");
  EXPECT_EQ(rig.camera.index, 4);
  EXPECT_EQ(rig.camera.intrinsics.width, 1920);
  EXPECT_EQ(rig.depth.driver, "openni2");
  EXPECT_EQ(rig.depth.uri, "1d27/0601@3/7");
  EXPECT_DOUBLE_EQ(rig.depth.intrinsics.fx, 575.8);
  EXPECT_TRUE(rig.scene.has_chessboard);
  EXPECT_TRUE(rig.calibration.empty());
  EXPECT_NE(text.find("# found: PrimeSense PS1080\n# (two lines)\ndepth:"), std::string::npos) << text;
  EXPECT_NE(text.find("placeholder"), std::string::npos);
}

// A real camera's controls are read in the order written; a misspelt one names its key.
TEST(Rig, CameraControlsAreReadInOrderAndCheckedByName) {
  const std::string path = test::OutputDir() + "/controls_rig.yaml";
  StarterRig s;
  std::string text = StarterRigYaml(s);
  const std::string at = "  driver: opencv";
  const auto insert = [&](const std::string& controls) {
    std::string t = text;
    t.insert(t.find(at) + at.size(), "\n  controls: " + controls);
    std::ofstream(path) << t;
  };
  insert("{auto_exposure: false, exposure: 156, gain: 0, autofocus: false, focus: 30}");
  const Rig rig = LoadRig(path);
  ASSERT_EQ(rig.camera.controls.size(), 5u);
  EXPECT_EQ(rig.camera.controls[0], (std::pair<std::string, double>{"auto_exposure", 0}));
  EXPECT_EQ(rig.camera.controls[1], (std::pair<std::string, double>{"exposure", 156}));
  EXPECT_EQ(rig.camera.controls[4], (std::pair<std::string, double>{"focus", 30}));
  insert("{exposure: 156, gian: 0}");
  try {
    LoadRig(path);
    ADD_FAILURE() << "a misspelt control was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("camera.controls.gian"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gain"), std::string::npos) << e.what();
  }
  // A recording or a stream instead of the device: a path beside the rig file, a URL as written.
  insert("{}\n  uri: stream/%06d.png");
  EXPECT_EQ(LoadRig(path).camera.uri, test::OutputDir() + "/stream/%06d.png");
  insert("{}\n  uri: rtsp://10.0.0.5/live");
  EXPECT_EQ(LoadRig(path).camera.uri, "rtsp://10.0.0.5/live");
}

}  // namespace
}  // namespace sar::rig
