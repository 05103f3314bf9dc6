// Is the part where the step puts it? The placement check on the realistic twin (structured
// light, calibrated as on a bench), against the twin's ground truth (issue #11): the bearing on
// the housing's boss placed, offset, not seated, missing; the shaft put there instead; a hand
// over it; an unknown block there.
#include "sar/tracking/placement.h"

#include <gtest/gtest.h>

#include "sar/assets/primitives.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "sar/tracking/tracking.h"
#include "test_support.h"

namespace sar::tracking {
namespace {

using Verdict = PlacementReading::Verdict;

class PlacementTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    platform_ = gfx::CreatePlatform().release();
    const std::string demo = test::SourceDir() + "/content/demo/";
    registration::ModelOptions mo;
    const std::string cache = test::OutputDir() + "/placement_models";
    for (const char* name : {"bearing", "shaft", "cover"}) {
      const auto model = registration::Model::Prepare(LoadMesh(demo + "parts/" + name + ".glb"), 1.0, mo, cache);
      candidates_->push_back({name, model, FindTurnSymmetry(*model)});
      std::cout << "[ figures  ] " << name << ": turn symmetry of order " << candidates_->back().symmetry.order << "\n";
    }
    housing_model_ = new std::shared_ptr<const registration::Model>(
        registration::Model::Prepare(LoadMesh(demo + "gearbox_housing.glb"), 1.0, mo, cache));
  }
  static void TearDownTestSuite() {
    delete platform_;
    delete housing_model_;
    candidates_->clear();
  }

  // The realistic twin with the housing where the demo's fixture holds it, and the parts given.
  static rig::Rig Bench() {
    rig::Rig rig = devices::LoadCalibratedRig("sim");
    rig.scene.hand.clear();
    std::erase_if(rig.scene.parts, [](const rig::SimPart& p) { return p.name != "housing"; });  // not those in bins
    return rig;
  }
  static void AddPart(rig::Rig* rig, const std::string& name, const Pose& pose) {
    rig::SimPart p;
    p.name = name;
    p.mesh = test::SourceDir() + "/content/demo/parts/" + name + ".glb";
    p.albedo = {0.7, 0.7, 0.72};
    p.workbench_from_object = pose;
    rig->scene.parts.push_back(p);
  }
  static Pose HousingTruth() { return Pose::FromEulerXyz(0, 0, 20 * M_PI / 180, {0.0, 0.20, 0.0}); }

  // What the runtime knows of the housing: its tracked pose after a second of frames.
  static Pose TrackHousing(sim::Simulator& sim, const rig::Rig& rig) {
    TrackerOptions to;
    to.model.up_in_model = registration::ModelOptions::UpFrom(HousingTruth());
    PartTracker tracker(*housing_model_, rig.depth.intrinsics, rig.depth.workbench_from_device, to);
    PoseEstimate e;
    for (int i = 0; i < 30; ++i) {
      DepthFrame f = sim.RenderDepth(i / 30.0, 1000 + i);
      devices::CorrectDepth(rig, &f);
      e = tracker.Update(f);
    }
    EXPECT_TRUE(e.valid) << e.reason;
    const Eigen::Vector3d d = HousingTruth().Inverse() * (e.workbench_from_part * Eigen::Vector3d(0.02, 0, 0.076));
    std::cout << "[ figures  ] the tracked housing at the boss, off by (" << (d.x() - 0.02) * 1000 << ", "
              << d.y() * 1000 << ", " << (d.z() - 0.076) * 1000 << ") mm in its frame\n";
    return e.workbench_from_part;
  }

  // The check of the bearing on the boss, `checks` times, each on kPooled frames: the verdicts.
  static constexpr int kPooled = 15;  // half a second: the settle time
  static std::vector<PlacementReading> CheckBearing(const rig::Rig& rig, int checks = 4) {
    return CheckPart(rig, *candidates_, {}, checks);
  }
  // The check of candidates[0] where it goes, with the parts `below` in place on the housing.
  static std::vector<PlacementReading> CheckPart(const rig::Rig& rig,
                                                 const std::vector<PlacementCandidate>& candidates,
                                                 const std::vector<std::string>& below,
                                                 int checks) {
    sim::Simulator sim(rig, *platform_);
    // The housing tracked on its own first, as the session does before the parts go on it.
    const Pose away = Pose::FromEulerXyz(0, 0, 0, {3.0, 3.0, 0.0});
    for (const rig::SimPart& p : rig.scene.parts)
      if (p.name != "housing") sim.SetPartPose(p.name, away);
    const Pose housing = TrackHousing(sim, rig);
    for (const rig::SimPart& p : rig.scene.parts)
      if (p.name != "housing") sim.SetPartPose(p.name, p.workbench_from_object);
    std::vector<KnownSurface> known = {{*housing_model_, housing}};
    for (const std::string& name : below) {
      for (const PlacementCandidate& c : *candidates_)
        if (c.name == name) known.push_back({c.model, housing});
    }
    const PlacementCheck check(rig.depth.intrinsics, rig.depth.workbench_from_device);
    std::vector<PlacementReading> out;
    for (int i = 0; i < checks; ++i) {
      std::vector<DepthFrame> frames;
      std::vector<const DepthFrame*> pooled;
      for (int k = 0; k < kPooled; ++k) {
        frames.push_back(sim.RenderDepth(2.0 + (i * kPooled + k) / 30.0, 2000 + i * kPooled + k));
        devices::CorrectDepth(rig, &frames.back());
      }
      for (const DepthFrame& f : frames) pooled.push_back(&f);
      out.push_back(check.Check(pooled, candidates, housing, 0.002, 3 * M_PI / 180, known));
      std::cout << "[ figures  ] " << ToString(out.back().verdict) << ": " << out.back().reason << " ("
                << out.back().new_points << " new readings, " << out.back().hand_points << " of a hand, "
                << out.back().seconds * 1000 << " ms)\n";
    }
    return out;
  }

  static gfx::Platform* platform_;
  static std::vector<PlacementCandidate>* candidates_;
  static std::shared_ptr<const registration::Model>* housing_model_;
};
gfx::Platform* PlacementTest::platform_ = nullptr;
std::vector<PlacementCandidate>* PlacementTest::candidates_ = new std::vector<PlacementCandidate>;
std::shared_ptr<const registration::Model>* PlacementTest::housing_model_ = nullptr;

TEST_F(PlacementTest, TheBearingOnItsBossIsPlaced) {
  rig::Rig rig = Bench();
  AddPart(&rig, "bearing", HousingTruth());
  for (const PlacementReading& r : CheckBearing(rig)) {
    EXPECT_EQ(r.verdict, Verdict::kPlaced) << r.reason;
    EXPECT_EQ(r.part, "bearing");
    EXPECT_LT(r.offset_m.norm(), 0.002);
    EXPECT_GT(r.confidence, 0.5);
  }
}

TEST_F(PlacementTest, AnOffsetOrUnseatedBearingIsInTheWrongPoseByHowMuch) {
  // Moved along the housing's x (about the depth sensor's baseline), across it, and raised.
  for (const Eigen::Vector3d& off : {Eigen::Vector3d(0.006, 0, 0),
                                     Eigen::Vector3d(-0.006, 0, 0),
                                     Eigen::Vector3d(0, 0.006, 0),
                                     Eigen::Vector3d(0, 0, 0.004)}) {
    rig::Rig rig = Bench();
    AddPart(&rig, "bearing", HousingTruth() * Pose(Eigen::Quaterniond::Identity(), off));
    for (const PlacementReading& r : CheckBearing(rig, 2)) {
      EXPECT_EQ(r.verdict, Verdict::kWrongPose) << r.reason;
      // Against the tracked housing, whose own error at the boss is about a millimetre. Along the
      // baseline the emitter's shadow hides one side of the bearing's rim, and a move reads
      // short: 6 mm as 3.5-4.5 mm (across it 5.7-6.5, raised 4 mm 4.1-4.2).
      const double tolerance = std::abs(off.x()) > 0 ? 0.003 : 0.002;
      EXPECT_NEAR((r.offset_m - off).norm(), 0, tolerance) << r.reason;
      EXPECT_GT(r.offset_m.dot(off.normalized()), 0.5 * off.norm()) << "the right way: " << r.reason;
    }
  }
}

TEST_F(PlacementTest, NothingOnTheBossIsMissing) {
  for (const PlacementReading& r : CheckBearing(Bench())) EXPECT_EQ(r.verdict, Verdict::kMissing) << r.reason;
}

TEST_F(PlacementTest, TheShaftWhereTheBearingGoesIsTheWrongPart) {
  rig::Rig rig = Bench();
  AddPart(&rig, "shaft", HousingTruth());
  for (const PlacementReading& r : CheckBearing(rig, 2)) {
    EXPECT_EQ(r.verdict, Verdict::kWrongPart) << r.reason;
    EXPECT_EQ(r.part, "shaft");
  }
}

TEST_F(PlacementTest, AHandOverTheBearingObstructsTheCheck) {
  rig::Rig rig = Bench();
  AddPart(&rig, "bearing", HousingTruth());
  const Eigen::Vector3d top = HousingTruth() * Eigen::Vector3d(0.02, 0, 0.082);
  rig.scene.hand = {{0.0, top + Eigen::Vector3d(0, 0, 0.04)}};
  for (const PlacementReading& r : CheckBearing(rig)) EXPECT_EQ(r.verdict, Verdict::kObstructed) << r.reason;
}

// The hand that has just let go of the bearing rises from it. The frames with the hand over it
// are left out of the pool, yet they show the bearing there, and the reading holds from the first
// of them, not from the first frame clear of the hand (the settle time counts from it). Before
// that the bearing was still coming down in the hand, 5 mm up: those frames do not count.
TEST_F(PlacementTest, TheBearingHoldsFromWhenTheHandLetGoOfIt) {
  rig::Rig rig = Bench();
  AddPart(&rig, "bearing", HousingTruth());
  sim::Simulator sim(rig, *platform_);
  sim.SetPartPose("bearing", Pose::FromEulerXyz(0, 0, 0, {3.0, 3.0, 0.0}));
  const Pose housing = TrackHousing(sim, rig);
  const Eigen::Vector3d top = HousingTruth() * Eigen::Vector3d(0.02, 0, 0.082);
  std::vector<DepthFrame> frames;
  for (int k = 0; k < kPooled; ++k) {
    const double t = 2.0 + k / 30.0;
    if (k < 5) {  // held, coming down
      sim.SetPartPose("bearing", HousingTruth() * Pose(Eigen::Quaterniond::Identity(), {0, 0, 0.005}));
      sim.SetHand({{0.0, top + Eigen::Vector3d(0, 0, 0.005)}});
    } else if (k < 10) {  // let go, the hand rising from it
      sim.SetPartPose("bearing", HousingTruth());
      sim.SetHand({{0.0, top + Eigen::Vector3d(0, 0, 0.03 + 0.005 * (k - 5))}});
    } else {
      sim.SetHand({});
    }
    frames.push_back(sim.RenderDepth(t, 3000 + k));
    devices::CorrectDepth(rig, &frames.back());
  }
  std::vector<const DepthFrame*> pooled;
  for (const DepthFrame& f : frames) pooled.push_back(&f);
  const PlacementCheck check(rig.depth.intrinsics, rig.depth.workbench_from_device);
  const PlacementReading r =
      check.Check(pooled, *candidates_, housing, 0.002, 3 * M_PI / 180, {{*housing_model_, housing}});
  std::cout << "[ figures  ] " << ToString(r.verdict) << ": " << r.reason << ", " << r.frames
            << " frames pooled, holds from frame " << std::lround((r.first_frame_s - 2.0) * 30) << "\n";
  EXPECT_EQ(r.verdict, Verdict::kPlaced) << r.reason;
  EXPECT_EQ(r.frames, 5) << "the frames with a hand over the bearing are left out";
  EXPECT_NEAR(r.first_frame_s, frames[5].timestamp_s, 1e-6) << "from when the hand let go";
}

// A hand beside the bearing, in the place looked at but not over the bearing, hides nothing of
// it: the bearing is placed, not obstructed.
TEST_F(PlacementTest, AHandBesideTheBearingDoesNotObstructIt) {
  rig::Rig rig = Bench();
  AddPart(&rig, "bearing", HousingTruth());
  const Eigen::Vector3d top = HousingTruth() * Eigen::Vector3d(0.02, 0, 0.082);
  rig.scene.hand = {{0.0, top + Eigen::Vector3d(0.04, 0, 0.04)}};
  for (const PlacementReading& r : CheckBearing(rig, 2)) EXPECT_EQ(r.verdict, Verdict::kPlaced) << r.reason;
}

TEST_F(PlacementTest, AnUnknownBlockThereIsNoneOfTheParts) {
  const std::string block = test::OutputDir() + "/placement_block.glb";
  SaveGlb(block,
          MakeMesh({Transformed(MakeBox({0.05f, 0.025f, 0.025f}),
                                Eigen::Affine3f(Eigen::Translation3f(0.02f, 0, 0.0825f)))}));
  rig::Rig rig = Bench();
  rig::SimPart p;
  p.name = "block";
  p.mesh = block;
  p.workbench_from_object = HousingTruth();
  rig.scene.parts.push_back(p);
  for (const PlacementReading& r : CheckBearing(rig, 2)) EXPECT_EQ(r.verdict, Verdict::kUnknown) << r.reason;
}

// The cover has a breather off its middle: turned a quarter, most of it lies where it did, and
// only the breather says it is wrong. The symmetry finder sees the turns as lookalikes, and the
// check tells them apart.
TEST_F(PlacementTest, ACoverTurnedAQuarterIsTurnedByItsBreather) {
  const auto find = [](const std::string& name) {
    for (const PlacementCandidate& c : *candidates_)
      if (c.name == name) return c;
    return PlacementCandidate{};
  };
  EXPECT_TRUE(find("bearing").symmetry.continuous());
  EXPECT_TRUE(find("shaft").symmetry.continuous()) << "the gear's teeth move under 4 mm";
  EXPECT_TRUE(find("bearing").symmetry.lookalike_deg.empty());
  const PlacementCandidate cover = find("cover");
  EXPECT_EQ(cover.symmetry.order, 1) << "the breather";
  EXPECT_EQ(cover.symmetry.lookalike_deg, (std::vector<double>{90, 180, 270}));
  const Eigen::Vector3d mid = cover.model->bounds().center().cast<double>();
  for (double deg : {0.0, 90.0, 180.0}) {
    rig::Rig rig = Bench();
    AddPart(&rig, "bearing", HousingTruth());
    AddPart(&rig, "shaft", HousingTruth());
    AddPart(&rig,
            "cover",
            HousingTruth() * Pose(Eigen::Quaterniond::Identity(), mid) *
                Pose::FromEulerXyz(0, 0, deg * M_PI / 180, {0, 0, 0}) * Pose(Eigen::Quaterniond::Identity(), -mid));
    for (const PlacementReading& r : CheckPart(rig, {cover}, {"bearing", "shaft"}, 2)) {
      if (deg == 0) {
        EXPECT_EQ(r.verdict, Verdict::kPlaced) << r.reason;
        EXPECT_GT(r.turn_margin, 0.02) << r.reason;
      } else {
        EXPECT_EQ(r.verdict, Verdict::kWrongPose) << deg << ": " << r.reason;
        EXPECT_NEAR(r.angle_deg, deg, 3) << r.reason;
        EXPECT_LT(r.offset_m.norm(), 0.003) << "turned in place: " << r.reason;
      }
    }
  }
}

}  // namespace
}  // namespace sar::tracking
