// The device factory: each driver of the rig file opens the source it names, a reopened
// simulated sensor goes on where the last one stopped, and a device that is not there is an
// InputError that names the rig's key.
#include "sar/devices/devices.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "sar/core/error.h"
#include "sar/gfx/platform.h"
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

}  // namespace
}  // namespace sar::devices
