// Which parts are on the bench? The bench recognizer on the realistic twin (structured light,
// calibrated as on a bench), against the twin's ground truth (issue #11): the housing in its
// fixture, the shaft lying on its side, the cover upright, the bearing in a bin, and a mug that
// is none of them. tests/recognition_bench measures it over many cluttered benches.
#include "sar/tracking/recognition.h"

#include <gtest/gtest.h>

#include <map>

#include "sar/assets/primitives.h"
#include "sar/core/error.h"
#include "sar/devices/devices.h"
#include "sar/gfx/platform.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace sar::tracking {
namespace {

using Kind = RecognizedObject::Kind;

// A pose for `model` turned by `rx` about x then `yaw` about z, the middle of its footprint at
// (x, y), standing on z = floor.
Pose Rest(const registration::Model& model, double rx, double yaw, double x, double y, double floor) {
  const Pose r = Pose::FromEulerXyz(0, 0, yaw, {0, 0, 0}) * Pose::FromEulerXyz(rx, 0, 0, {0, 0, 0});
  Eigen::AlignedBox3d b;
  for (const Eigen::Vector3f& p : model.points()) b.extend(r * p.cast<double>());
  return Pose(Eigen::Quaterniond::Identity(), {x - b.center().x(), y - b.center().y(), floor - b.min().z()}) * r;
}

// The mean distance of the model's points at `est` to the nearest model point at `truth`, mm.
double AddS(const registration::Model& m, const Pose& truth, const Pose& est) {
  const Pose rel = truth.Inverse() * est;
  double sum = 0;
  for (const Eigen::Vector3f& p : m.points()) {
    const Eigen::Vector3f q = (rel * p.cast<double>()).cast<float>();
    const int j = m.Nearest(q);
    sum += j < 0 ? 0.05 : (m.points()[static_cast<size_t>(j)] - q).norm();
  }
  return 1000 * sum / m.points().size();
}

TEST(RecognitionTest, EveryPartOnTheBenchIsNamedWhereItIsAndAMugIsNot) {
  const std::string demo = test::SourceDir() + "/content/demo/";
  const std::string cache = test::OutputDir() + "/recognition_models";
  std::map<std::string, std::shared_ptr<const registration::Model>> models;
  std::vector<KnownPart> parts;
  for (const char* name : {"housing", "bearing", "shaft", "cover", "bolt"}) {
    const std::string mesh =
        std::string(name) == "housing" ? demo + "gearbox_housing.glb" : demo + "parts/" + name + ".glb";
    parts.push_back(PrepareKnownPart(name, LoadMesh(mesh), cache));
    models[name] = parts.back().model;
  }

  rig::Rig rig = devices::LoadCalibratedRig("sim");
  rig.scene.hand.clear();
  const Pose away = Pose::FromEulerXyz(0, 0, 0, {3.0, 3.0, 0.0});
  for (rig::SimPart& p : rig.scene.parts) p.in_bin.clear(), p.workbench_from_object = away;
  const std::string mug_path = test::OutputDir() + "/recognition_mug.glb";
  {
    std::vector<MeshPrimitive> p;
    p.push_back(Transformed(MakeCylinder(0.04f, 0.095f, 48), Eigen::Affine3f(Eigen::Translation3f(0, 0, 0.0475f))));
    p.push_back(Transformed(MakeBox({0.012f, 0.03f, 0.05f}), Eigen::Affine3f(Eigen::Translation3f(0.046f, 0, 0.05f))));
    SaveGlb(mug_path, MakeMesh(std::move(p), Eigen::Vector4f::Ones(), "mug"));
    rig::SimPart mug;
    mug.name = "mug", mug.mesh = mug_path, mug.albedo = {0.85, 0.85, 0.8}, mug.workbench_from_object = away;
    rig.scene.parts.push_back(mug);
  }
  auto platform = gfx::CreatePlatform();
  sim::Simulator sim(rig, *platform);
  BenchRecognizer recognizer(rig.depth.intrinsics, rig.depth.workbench_from_device, parts);
  // The bench as set up: the bins, no parts.
  std::vector<DepthFrame> empty;
  std::vector<const DepthFrame*> background;
  for (int i = 0; i < 30; ++i) {
    empty.push_back(sim.RenderDepth(i / 30.0, 100 + i));
    devices::CorrectDepth(rig, &empty.back());
  }
  for (const DepthFrame& f : empty) background.push_back(&f);
  recognizer.SetBackground(background);

  const rig::SimBin& left = rig.scene.bins[0];
  const std::map<std::string, Pose> truth = {
      {"housing", Pose::FromEulerXyz(0, 0, 20 * M_PI / 180, {0.0, 0.20, 0.0})},
      {"shaft", Rest(*models["shaft"], M_PI / 2, 0.6, -0.20, 0.10, 0)},
      {"cover", Rest(*models["cover"], 0, 0.3, 0.20, 0.32, 0)},
      {"bearing",
       Rest(*models["bearing"],
            0,
            0,
            left.workbench_from_bin.translation().x(),
            left.workbench_from_bin.translation().y(),
            left.wall_m)},
  };
  for (const auto& [name, pose] : truth) sim.SetPartPose(name, pose);
  const Eigen::Vector3d mug_at(-0.15, 0.34, 0);
  sim.SetPartPose("mug", Pose(Eigen::Quaterniond::Identity(), mug_at));
  // A finger 4 cm over the cover: a bolt-sized cylinder, but floating.
  double cover_top = -1;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d v =
        models["cover"]->bounds().corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>();
    cover_top = std::max(cover_top, (truth.at("cover") * v).z());
  }
  const Eigen::Vector3d fingertip(0.20, 0.32, cover_top + 0.04);
  sim.SetHand({{0.0, fingertip}});
  // Half a second of the still bench, pooled.
  std::vector<DepthFrame> still;
  std::vector<const DepthFrame*> pooled;
  for (int i = 0; i < 15; ++i) {
    still.push_back(sim.RenderDepth(1.0 + i / 30.0, 200 + i));
    devices::CorrectDepth(rig, &still.back());
  }
  for (const DepthFrame& x : still) pooled.push_back(&x);
  const BenchRecognition r = recognizer.Recognize(StillDepth(pooled), static_cast<int>(pooled.size()));
  std::cout << "[ figures  ] " << r.clusters << " objects, " << r.foreground_points << " readings; segmentation "
            << r.segment_s * 1000 << " ms, search " << r.search_s * 1000 << " ms\n";

  std::map<std::string, int> named;
  for (const RecognizedObject& o : r.objects) {
    std::cout << "[ figures  ] " << ToString(o.kind) << ": " << o.reason << "\n";
    // Nothing is named a part where the mug stands.
    if (o.kind == Kind::kPart) {
      EXPECT_GT((o.box.center() - mug_at).head<2>().norm(), 0.06) << "the mug was taken for the " << o.part;
    }
    if (o.kind != Kind::kPart) continue;
    EXPECT_FALSE((o.box.center() - fingertip).head<2>().norm() < 0.05 && o.box.max().z() > cover_top + 0.015)
        << "the finger was taken for the " << o.part;
    ++named[o.part];
    ASSERT_TRUE(truth.count(o.part)) << o.part;
    const double e = AddS(*models[o.part], truth.at(o.part), o.workbench_from_part);
    std::cout << "[ figures  ] the " << o.part << ": " << e << " mm from the truth (ADD-S)\n";
    EXPECT_LT(e, 3.0) << o.part;
    EXPECT_GE(o.confidence, RecognitionOptions().min_confidence);
  }
  for (const auto& [name, pose] : truth) EXPECT_EQ(named[name], 1) << "the " << name;
  // The empty right bin's floor is ground: none of its readings is kept. (Where a part shades
  // it, it reads a little high here and there, and those readings made objects named bolts and
  // bearings before RecognitionOptions::ground_m.) Its walls' faces seen edge on may leave a few.
  const rig::SimBin& right = rig.scene.bins[1];
  const Eigen::Vector3d middle = right.workbench_from_bin.translation();
  const Eigen::Vector2d half = right.size_m.head<2>() / 2 - Eigen::Vector2d::Constant(2 * right.wall_m);
  auto on_floor = [&](const BenchRecognizer& b) {
    int n = 0;
    for (const Eigen::Vector3f& p : b.Foreground(StillDepth(pooled), static_cast<int>(pooled.size())))
      n += ((p.head<2>().cast<double>() - middle.head<2>()).cwiseAbs() - half).maxCoeff() < 0;
    return n;
  };
  RecognitionOptions no_ground;
  no_ground.ground_m = 0;
  BenchRecognizer without(rig.depth.intrinsics, rig.depth.workbench_from_device, parts, no_ground);
  without.SetBackground(background);
  const int kept = on_floor(recognizer), kept_without = on_floor(without);
  std::cout << "[ figures  ] readings kept on the empty right bin's floor: " << kept << " (without the ground rule "
            << kept_without << ")\n";
  EXPECT_EQ(kept, 0);
  // Something unknown stands where the mug is.
  bool mug = false;
  for (const RecognizedObject& o : r.objects)
    mug = mug || (o.kind == Kind::kUnknown && (o.box.center() - mug_at).head<2>().norm() < 0.06);
  EXPECT_TRUE(mug);
}

// How a part can lie on the bench: a cube on any of its six faces, about as often each; a plate
// (60 x 40 x 4 mm) on its faces most often, then on its edges. The truth is the boxes' faces.
TEST(RecognitionTest, APartRestsOnTheFacesItCanStandOn) {
  registration::ModelOptions mo;
  mo.visible_only = false;
  const auto cube = registration::Model::Prepare(
      MakeMesh({MakeBox({0.04f, 0.04f, 0.04f})}, Eigen::Vector4f::Ones(), "cube"), 1.0, mo, "");
  const std::vector<Eigen::Vector3d> on_cube = FindRests(*cube);
  ASSERT_EQ(on_cube.size(), 6u);
  for (const Eigen::Vector3d& d : on_cube)
    EXPECT_GT(d.cwiseAbs().maxCoeff(), std::cos(4 * M_PI / 180)) << d.transpose();
  const auto plate = registration::Model::Prepare(
      MakeMesh({MakeBox({0.06f, 0.04f, 0.004f})}, Eigen::Vector4f::Ones(), "plate"), 1.0, mo, "");
  const std::vector<Eigen::Vector3d> on_plate = FindRests(*plate);
  ASSERT_GE(on_plate.size(), 2u);
  EXPECT_GT(std::abs(on_plate[0].z()), std::cos(4 * M_PI / 180)) << on_plate[0].transpose();
  EXPECT_GT(std::abs(on_plate[1].z()), std::cos(4 * M_PI / 180)) << on_plate[1].transpose();
  EXPECT_LT(on_plate[0].dot(on_plate[1]), -0.99);
  for (size_t i = 2; i < on_plate.size(); ++i) EXPECT_LT(std::abs(on_plate[i].z()), 0.1) << on_plate[i].transpose();
}

TEST(RecognitionTest, APartWithoutAModelIsAnError) {
  PinholeCamera k;
  k.width = 4, k.height = 4, k.fx = k.fy = 4, k.cx = k.cy = 1.5;
  EXPECT_THROW(BenchRecognizer(k, Pose(), {{"bolt", nullptr, {}}}), InputError);
}

}  // namespace
}  // namespace sar::tracking
