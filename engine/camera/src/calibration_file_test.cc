#include "sar/camera/calibration_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "test_support.h"

namespace sar {
namespace {

CalibrationFile Example() {
  DeviceCalibration p;
  p.name = "projector";
  p.intrinsics.width = 1280, p.intrinsics.height = 800;
  p.intrinsics.fx = 1710.5, p.intrinsics.fy = 1702.25, p.intrinsics.skew = 0.75;
  p.intrinsics.cx = 633.1, p.intrinsics.cy = 795.4;
  p.intrinsics.distortion = {0.01, -0.02, 0.0005, -0.0003, 0.004};
  p.workbench_from_device = Pose::FromEulerXyz(3.0, 0.05, 0.1, Eigen::Vector3d(0.02, -0.35, 0.95));
  p.rms_reprojection_error_px = 0.18;
  DeviceCalibration c = p;
  c.name = "camera";
  c.rms_reprojection_error_px.reset();
  return {{p, c}};
}

std::string Write(const std::string& name, const std::string& text) {
  const std::string path = test::OutputDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

std::string ExpectError(const std::string& path) {
  try {
    LoadCalibrationFile(path);
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().file, path);
    return e.what();
  }
  ADD_FAILURE() << "no error for " << path;
  return "";
}

TEST(CalibrationFile, RoundTrip) {
  const std::string path = test::OutputDir() + "/calib_roundtrip.yml";
  SaveCalibrationFile(path, Example());
  const CalibrationFile back = LoadCalibrationFile(path);
  ASSERT_EQ(back.devices.size(), 2u);
  const DeviceCalibration& p = *back.Find("projector");
  const CalibrationFile example = Example();  // a reference into a temporary would dangle (ASan)
  const DeviceCalibration& e = example.devices[0];
  EXPECT_EQ(p.intrinsics.width, 1280);
  EXPECT_DOUBLE_EQ(p.intrinsics.skew, 0.75);
  EXPECT_DOUBLE_EQ(p.intrinsics.cy, 795.4);
  EXPECT_DOUBLE_EQ(p.intrinsics.distortion.k3, 0.004);
  EXPECT_LT((p.workbench_from_device.Matrix() - e.workbench_from_device.Matrix()).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(*p.rms_reprojection_error_px, 0.18);
  EXPECT_FALSE(back.Find("camera")->rms_reprojection_error_px);
  EXPECT_EQ(back.Find("sensor"), nullptr);
}

TEST(CalibrationFile, ErrorsNameFileAndKey) {
  const std::string good = test::OutputDir() + "/calib_good.yml";
  SaveCalibrationFile(good, Example());
  const std::string text = ReadFile(good);
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };

  EXPECT_NE(ExpectError(Write("c1.yml", replace("image_width", "image_widht"))).find("projector.image_width"),
            std::string::npos);
  EXPECT_NE(ExpectError(Write("c2.yml", replace("version: 1", "version: 7"))).find("version"), std::string::npos);
  EXPECT_NE(ExpectError(Write("c3.yml", replace("rows: 1", "rows: 2"))).find("distortion_coefficients"),
            std::string::npos);
  EXPECT_NE(ExpectError(Write("c4.yml", replace("camera_matrix", "camera_matrx"))).find("projector.camera_matrix"),
            std::string::npos);
  // Truncated in the middle and pure garbage: a clear error, no crash.
  ExpectError(Write("c5.yml", text.substr(0, text.size() / 2)));
  ExpectError(Write("c6.yml", std::string("\x89PNG\r\n\x1a\n\0\0garbage", 16)));
  EXPECT_NE(ExpectError(test::OutputDir() + "/does_not_exist.yml").find("cannot open"), std::string::npos);
  try {
    LoadDeviceCalibration(good, "sensor");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sensor"), std::string::npos);
  }
}

DepthCorrection ExampleCorrection() {
  DepthCorrection c;
  c.width = 640, c.height = 480, c.cols = 4, c.rows = 3;
  for (int i = 0; i < 12; ++i) c.inverse_depth_offset_per_m.push_back(0.001 * (i - 6));
  return c;
}

TEST(DepthCorrection, RoundTripAndErrors) {
  CalibrationFile f = Example();
  DeviceCalibration s = f.devices[1];
  s.name = "sensor";
  s.depth_correction = ExampleCorrection();
  f.devices.push_back(s);
  const std::string path = test::OutputDir() + "/calib_depth_correction.yml";
  SaveCalibrationFile(path, f);
  const CalibrationFile back = LoadCalibrationFile(path);
  ASSERT_TRUE(back.Find("sensor")->depth_correction);
  EXPECT_FALSE(back.Find("camera")->depth_correction);
  const DepthCorrection& c = *back.Find("sensor")->depth_correction;
  EXPECT_EQ(c.cols, 4);
  EXPECT_EQ(c.rows, 3);
  EXPECT_EQ(c.inverse_depth_offset_per_m, ExampleCorrection().inverse_depth_offset_per_m);

  const std::string text = ReadFile(path);
  const auto broken = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return Write("depth_correction_broken.yml", t.replace(at, from.size(), to));
  };
  EXPECT_NE(ExpectError(broken("inverse_depth_offset_per_m", "inverse_depth_offset")).find("sensor.depth_correction"),
            std::string::npos);
  EXPECT_NE(ExpectError(broken("-6.0000000000000001e-03", "9.0")).find("implausible"), std::string::npos);
}

TEST(DepthCorrection, BilinearOffsetAndInverseDepthArithmetic) {
  DepthCorrection c;
  c.width = 101, c.height = 51, c.cols = 2, c.rows = 2;
  c.inverse_depth_offset_per_m = {0.0, 0.002, 0.004, 0.006};
  EXPECT_DOUBLE_EQ(c.Offset(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(c.Offset(100, 50), 0.006);
  EXPECT_NEAR(c.Offset(50, 25), 0.003, 1e-12);  // the mean of the four corners
  // A reading of 1000 mm at the far corner: 1/z = 1 - 0.006 /m, z = 1006.04 mm.
  std::vector<uint16_t> d(101 * 51, 1000);
  d[0] = 0;
  c.Apply(&d, 101, 51);
  EXPECT_EQ(d[0], 0);  // no reading stays none
  EXPECT_EQ(d[101 * 51 - 1], 1006);
  EXPECT_EQ(d[100], 1002);  // top right: 0.002 /m
  // A frame of another size reads the grid stretched to it.
  std::vector<uint16_t> half(51 * 26, 1000);
  c.Apply(&half, 51, 26);
  EXPECT_EQ(half.back(), 1006);
}

}  // namespace
}  // namespace sar
