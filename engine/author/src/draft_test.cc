// A lesson drafted from a STEP assembly written here with Open CASCADE's XDE writer: a plate, a
// post standing on it and a cap on the post, put in the file in another order than they go on.
#include "sar/author/draft.h"

#include <gtest/gtest.h>

#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <STEPCAFControl_Writer.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <filesystem>
#include <fstream>

#include "sar/assets/image.h"
#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/gfx/platform.h"
#include "sar/lesson/compose.h"
#include "sar/lesson/lesson.h"
#include "sar/scene/scene_renderer.h"
#include "test_support.h"

namespace sar::author {
namespace {

std::string Out(const std::string& name) {
  const std::string dir = test::OutputDir() + "/draft";
  std::filesystem::create_directories(dir);
  return dir + "/" + name;
}

// mm in the file. The cap first, then the plate (turned 90 degrees about z), then the post.
std::string WriteStack() {
  Message::DefaultMessenger()->ChangePrinters().Clear();
  const std::string path = Out("stack.step");
  Handle(TDocStd_Document) doc;
  XCAFApp_Application::GetApplication()->NewDocument("MDTV-XCAF", doc);
  Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
  const TDF_Label top = st->NewShape();
  TDataStd_Name::Set(top, "stack");
  auto add = [&](const TopoDS_Shape& shape, const char* product, const gp_Trsf& t, const char* name) {
    const TDF_Label part = st->AddShape(shape, false);
    TDataStd_Name::Set(part, product);
    TDataStd_Name::Set(st->AddComponent(top, part, TopLoc_Location(t)), name);
  };
  gp_Trsf cap, plate, post;
  cap.SetTranslation(gp_Vec(30, 20, 50));  // a 20 x 20 x 6 box on the post's top (z 10 + 40)
  plate.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), M_PI / 2);
  plate.SetTranslationPart(gp_Vec(80, 0, 0));  // 80 x 60 x 10 turned: x 0..60, y 0..80
  post.SetTranslation(gp_Vec(40, 30, 10));     // r 6, 40 high, on the plate
  add(BRepPrimAPI_MakeBox(20, 20, 6).Shape(), "cap", cap, "cap");
  add(BRepPrimAPI_MakeBox(80, 60, 10).Shape(), "plate", plate, "base plate");
  add(BRepPrimAPI_MakeCylinder(6, 40).Shape(), "post", post, "post");
  st->UpdateAssemblies();
  STEPCAFControl_Writer writer;
  writer.SetNameMode(true);
  EXPECT_TRUE(writer.Transfer(doc, STEPControl_AsIs));
  EXPECT_EQ(writer.Write(path.c_str()), IFSelect_RetDone);
  return path;
}

TEST(Draft, StepsBottomUpWithPosesRelativeToTheBaseAndALessonThatChecksAndRenders) {
  CadOptions cad_options;
  cad_options.use_cache = false;
  const CadAssembly cad = LoadCad(WriteStack(), cad_options);
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  DraftOptions options;
  options.out_dir = Out("stack");
  std::filesystem::remove_all(options.out_dir);
  const Draft draft = DraftLesson(cad, options, &renderer);

  // The plate holds the others (the largest); the post stands on it, the cap on the post.
  ASSERT_EQ(draft.parts.size(), 3u);
  EXPECT_EQ(draft.parts[0].name, "base_plate");
  EXPECT_EQ(draft.parts[1].name, "post");
  EXPECT_EQ(draft.parts[2].name, "cap");
  // Poses relative to the plate, from the placements written: the post at (40, 30, 10) in the
  // assembly is, in the plate's frame (turned 90 degrees, at x 80), at (30, 40, 10).
  const Eigen::Vector3d post = draft.parts[1].base_from_part.translation();
  EXPECT_LT((post - Eigen::Vector3d(0.030, 0.040, 0.010)).norm(), 1e-9) << post.transpose();
  EXPECT_NEAR(draft.parts[1].base_from_part.AngleRad(), M_PI / 2, 1e-9);
  EXPECT_EQ(draft.parts[1].bin, "left");
  EXPECT_EQ(draft.parts[2].bin, "right");
  EXPECT_TRUE(draft.parts[0].bin.empty());

  // The lesson reads with no error, and the session's checks pass on it.
  std::vector<lesson::Problem> problems;
  const lesson::Lesson l = lesson::LoadLesson(draft.lesson, &problems);
  lesson::CheckLesson(l, {}, &problems);
  for (const auto& p : problems) std::cout << "[ problem  ] " << p.ToString() << "\n";
  ASSERT_FALSE(lesson::HasErrors(problems));
  ASSERT_EQ(l.steps.size(), 4u);  // the three parts and the inspection
  EXPECT_EQ(l.steps[2].id, "cap");
  EXPECT_EQ(l.steps[2].confirm.kind, lesson::Confirmation::Kind::kEvidence);
  // The plate stands on the bench, its footprint's middle on the fixture point.
  const lesson::Part* base = l.FindPart("base_plate");
  ASSERT_NE(base, nullptr);
  const Mesh plate = LoadMesh(base->mesh);
  Eigen::AlignedBox3d on_bench;
  for (const auto& p : plate.primitives)
    for (const auto& q : p.positions) on_bench.extend(base->workbench_from_part * q.cast<double>());
  EXPECT_NEAR(on_bench.min().z(), 0.0, 1e-6);
  EXPECT_NEAR(on_bench.center().x(), options.fixture_xy.x(), 1e-6);
  EXPECT_NEAR(on_bench.center().y(), options.fixture_xy.y(), 1e-6);
  // The cap where the file has it: on the post's top, 50 mm above the bench.
  const lesson::Part* cap = l.FindPart("cap");
  ASSERT_NE(cap, nullptr);
  const Eigen::AlignedBox3f cap_box = LoadMesh(cap->mesh).Bounds();
  EXPECT_NEAR((cap->workbench_from_part * cap_box.min().cast<double>()).z(), 0.050, 1e-6);
  EXPECT_NEAR(cap->workbench_from_part.translation().z(), 0.050, 1e-6);

  // Each step's picture shows its part in yellow: more yellow pixels than in the step before.
  ASSERT_EQ(l.steps[0].images.size(), 1u);
  auto yellow = [](const Image& img) {
    size_t n = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const uint8_t* p = img.at(x, y);
        n += p[0] > 150 && p[1] > 100 && p[2] < 60;
      }
    return n;
  };
  for (size_t i = 0; i < 3; ++i) {
    const Image img = LoadImage(l.steps[i].images.at(0).path);
    EXPECT_GT(yellow(img), 500u) << l.steps[i].images.at(0).path;
  }
  // The outlines load: edges green, faces dark.
  const Mesh outline = LoadMesh(options.out_dir + "/" + draft.parts[0].outline);
  EXPECT_GT(outline.TriangleCount(), plate.TriangleCount());
}

// --subassemblies: a plate and a sub-assembly of two posts give two steps, the pair's GLB both posts.
TEST(Draft, OneStepPerSubAssemblyOfTheTopLevel) {
  Message::DefaultMessenger()->ChangePrinters().Clear();
  const std::string path = Out("plate_and_pair.step");
  {
    Handle(TDocStd_Document) doc;
    XCAFApp_Application::GetApplication()->NewDocument("MDTV-XCAF", doc);
    Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
    const TDF_Label top = st->NewShape(), pair = st->NewShape();
    TDataStd_Name::Set(top, "bench_jig");
    TDataStd_Name::Set(pair, "post_pair");
    const TDF_Label plate = st->AddShape(BRepPrimAPI_MakeBox(80, 60, 10).Shape(), false);
    const TDF_Label post = st->AddShape(BRepPrimAPI_MakeCylinder(6, 40).Shape(), false);
    TDataStd_Name::Set(plate, "plate");
    TDataStd_Name::Set(post, "post");
    gp_Trsf a, b, up, shift;
    a.SetTranslation(gp_Vec(0, 1, 0));
    b.SetTranslation(gp_Vec(30, 0, 0));
    up.SetTranslation(gp_Vec(20, 30, 10));
    shift.SetTranslation(gp_Vec(1, 0, 0));
    TDataStd_Name::Set(st->AddComponent(pair, post, TopLoc_Location(a)), "post_a");
    TDataStd_Name::Set(st->AddComponent(pair, post, TopLoc_Location(b)), "post_b");
    TDataStd_Name::Set(st->AddComponent(top, plate, TopLoc_Location(shift)), "plate");
    TDataStd_Name::Set(st->AddComponent(top, pair, TopLoc_Location(up)), "posts");
    st->UpdateAssemblies();
    STEPCAFControl_Writer writer;
    writer.SetNameMode(true);
    ASSERT_TRUE(writer.Transfer(doc, STEPControl_AsIs));
    ASSERT_EQ(writer.Write(path.c_str()), IFSelect_RetDone);
  }
  CadOptions cad_options;
  cad_options.use_cache = false;
  const CadAssembly cad = LoadCad(path, cad_options);
  DraftOptions options;
  options.out_dir = Out("pair");
  EXPECT_EQ(DraftLesson(cad, options, nullptr).parts.size(), 3u);  // per part: plate, post_a, post_b
  options.subassemblies = true;
  const Draft draft = DraftLesson(cad, options, nullptr);
  ASSERT_EQ(draft.parts.size(), 2u);
  EXPECT_EQ(draft.parts[0].name, "plate");
  EXPECT_EQ(draft.parts[1].name, "posts");
  // Both posts in the pair's mesh, in the pair's frame: x from -6 to 36 mm, 40 mm high.
  const Eigen::AlignedBox3f box = LoadMesh(options.out_dir + "/" + draft.parts[1].mesh).Bounds();
  EXPECT_NEAR(box.min().x(), -0.006f, 1e-5f);
  EXPECT_NEAR(box.max().x(), 0.036f, 1e-5f);
  EXPECT_NEAR(box.sizes().z(), 0.040f, 1e-5f);
  // On the plate where the file has it: the plate is moved 1 mm along x, the pair at (20, 30, 10).
  EXPECT_LT((draft.parts[1].base_from_part.translation() - Eigen::Vector3d(0.019, 0.030, 0.010)).norm(), 1e-9);
}

// A lesson may name the STEP file itself wherever it names a mesh: read in the unit it says.
TEST(Draft, ALessonMayNameAStepFileAsAMesh) {
  const std::string dir = Out("step_lesson");
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(WriteStack(), dir + "/stack.step", std::filesystem::copy_options::overwrite_existing);
  std::ofstream(dir + "/lesson.yaml") << R"(version: 1
meta: {title: A STEP file as a mesh, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.3, 0.35], size_mm: [260, 200], text_mm: 13}
  buttons:
    - {name: next, action: next, centre: [0.1, 0.05], size_mm: [30, 30]}
parts:
  - {name: stack, mesh: stack.step, workbench_from_part: {translation: [0, 0.2, 0]}}
steps:
  - id: look
    title: Look
    models:
      - {mesh: stack.step, relative_to: stack, shading: outline}
)";
  std::vector<lesson::Problem> problems;
  const lesson::Lesson l = lesson::LoadLesson(dir + "/lesson.yaml", &problems);
  lesson::CheckLesson(l, {}, &problems);
  for (const auto& p : problems) std::cout << "[ problem  ] " << p.ToString() << "\n";
  ASSERT_FALSE(lesson::HasErrors(problems));
  // Millimetres in the file, metres here: the 80 x 60 mm plate turned, 56 mm high in all.
  EXPECT_EQ(l.parts.at(0).scale, 1.0);
  const Eigen::Vector3f size = LoadMesh(l.parts.at(0).mesh).Bounds().sizes();
  EXPECT_NEAR(size.x(), 0.060f, 1e-6f);
  EXPECT_NEAR(size.y(), 0.080f, 1e-6f);
  EXPECT_NEAR(size.z(), 0.056f, 1e-6f);
  EXPECT_EQ(l.steps.at(0).models.at(0).scale, 1.0);
}

TEST(Draft, ABaseThatNamesNoPartIsAnErrorListingTheParts) {
  CadOptions cad_options;
  cad_options.use_cache = false;
  const CadAssembly cad = LoadCad(WriteStack(), cad_options);
  DraftOptions options;
  options.out_dir = Out("bad_base");
  options.base = "housing";
  try {
    DraftLesson(cad, options, nullptr);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(e.message().find("stack/post"), std::string::npos) << e.message();
  }
  options.base = "";
  options.up = "w";
  EXPECT_THROW(DraftLesson(cad, options, nullptr), InputError);
  // With z the other way, the cap is the lowest after the plate.
  options.up = "-z";
  EXPECT_EQ(DraftLesson(cad, options, nullptr).parts.at(1).name, "cap");
}

}  // namespace
}  // namespace sar::author
