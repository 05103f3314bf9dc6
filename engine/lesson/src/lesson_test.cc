#include "sar/lesson/lesson.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "golden.h"
#include "sar/assets/image.h"
#include "sar/assets/primitives.h"
#include "sar/core/paths.h"
#include "sar/gfx/platform.h"
#include "sar/lesson/compose.h"
#include "sar/lesson/top_view.h"
#include "sar/rig/projector_view.h"
#include "sar/scene/scene_renderer.h"
#include "sar/sim/simulator.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace sar::lesson {
namespace {

View SimProjector() { return rig::ProjectorView(rig::LoadRig("sim")); }

std::string Demo() { return test::SourceDir() + "/content/demo/lesson.yaml"; }

TEST(Lesson, DemoLessonIsCleanOnTheSimulatedRig) {
  std::vector<Problem> problems;
  const Lesson l = LoadLesson(Demo(), &problems);
  const View projector = SimProjector();
  const View depth = rig::DepthView(rig::LoadRig("sim"));
  CheckLesson(l, {&projector, &depth}, &problems);
  for (const Problem& p : problems) ADD_FAILURE() << p.ToString();
  ASSERT_GE(l.steps.size(), 5u);
  // At least 4 part meshes, text on every step, images and video clips, and a final inspection
  // step that shows the product's outline.
  std::set<std::string> meshes;
  int videos = 0, images = 0;
  for (const Step& s : l.steps) {
    EXPECT_FALSE(s.text.empty()) << s.id;
    for (const Model& m : s.models) meshes.insert(m.mesh);
    videos += s.video.has_value();
    images += !s.images.empty();
  }
  EXPECT_GE(meshes.size(), 4u);
  EXPECT_GE(videos, 3);
  EXPECT_GE(images, 4);
  const Step& last = l.steps.back();
  ASSERT_FALSE(last.models.empty());
  EXPECT_EQ(last.models[0].shading, "outline");
  EXPECT_EQ(last.models[0].relative_to, "housing");
  EXPECT_EQ(last.jumps.at("redo_bolts"), "bolts");
}

// Every file in tests/data/lessons/bad names the problem it must produce:
//   # expect: line=N key=K message=M    (line 0: not checked)
TEST(Lesson, BrokenLessonCorpusReportsEachProblemWhereItIs) {
  const std::string dir = test::SourceDir() + "/tests/data/lessons/bad";
  const View projector = SimProjector();
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    ++files;
    const std::string path = entry.path().string();
    std::ifstream in(path);
    std::string header, expect;
    std::getline(in, header);
    std::getline(in, expect);
    if (expect.rfind("# expect (sar author check):", 0) == 0) {  // beyond the lesson module: tests/CMakeLists.txt
      --files;
      continue;
    }
    std::smatch m;
    ASSERT_TRUE(std::regex_match(expect, m, std::regex("# expect: line=(\\d+) key=(\\S*) message=(.*)"))) << path;
    const int line = std::stoi(m[1]);
    const std::string key = m[2], message = m[3];

    std::vector<Problem> problems;
    const Lesson l = LoadLesson(path, &problems);
    if (!HasErrors(problems)) CheckLesson(l, {&projector}, &problems);
    ASSERT_TRUE(HasErrors(problems)) << path << ": no error reported";
    bool found = false;
    for (const Problem& p : problems) {
      found = found ||
              (p.severity == Problem::Severity::kError && p.where.file == path && (line == 0 || p.where.line == line) &&
               p.where.key.find(key) != std::string::npos && p.message.find(message) != std::string::npos);
    }
    std::string all;
    for (const Problem& p : problems) all += "\n  " + p.ToString();
    EXPECT_TRUE(found) << entry.path().filename() << ": expected line " << line << ", key '" << key << "', message '"
                       << message << "'; got:" << all;
  }
  EXPECT_GE(files, 30);
}

TEST(Lesson, ProblemsAsJsonNameFileLineColumnAndKey) {
  std::vector<Problem> problems;
  LoadLesson(test::SourceDir() + "/tests/data/lessons/bad/24_misspelt_step_key.yaml", &problems);
  const std::string json = ProblemsToJson(problems);
  EXPECT_NE(json.find("\"line\": 19"), std::string::npos) << json;
  EXPECT_NE(json.find("\"column\": 5"), std::string::npos) << json;
  EXPECT_NE(json.find("\"key\": \"steps[0].txt\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"severity\": \"error\""), std::string::npos) << json;
}

TEST(Lesson, AssetPathsStayInsideTheLessonFolder) {
  const std::string root = test::OutputDir() + "/asset_paths";
  fs::remove_all(root);
  fs::create_directories(root + "/lesson/images");
  fs::create_directories(root + "/outside");
  std::ofstream(root + "/lesson/images/a.png") << "x";
  std::ofstream(root + "/outside/secret.png") << "x";
  fs::create_symlink("../../outside/secret.png", root + "/lesson/images/link.png");
  fs::create_symlink("a.png", root + "/lesson/images/inside_link.png");
  const std::string folder = root + "/lesson";
  std::string error;
  EXPECT_TRUE(ResolveAsset(folder, "images/a.png", &error)) << error;
  EXPECT_TRUE(ResolveAsset(folder, "images/inside_link.png", &error)) << error;
  EXPECT_FALSE(ResolveAsset(folder, "images/link.png", &error));
  EXPECT_NE(error.find("outside the lesson folder"), std::string::npos) << error;
  EXPECT_FALSE(ResolveAsset(folder, "../outside/secret.png", &error));
  EXPECT_FALSE(ResolveAsset(folder, "images/../images/a.png", &error));  // no '..' at all
  EXPECT_FALSE(ResolveAsset(folder, fs::absolute(root + "/lesson/images/a.png").string(), &error));
  EXPECT_NE(error.find("absolute"), std::string::npos);
  EXPECT_FALSE(ResolveAsset(folder, "images", &error));
  EXPECT_FALSE(ResolveAsset(folder, "", &error));
}

// Every problem of a step is reported, not only the first: here a missing image file in a step
// whose layout has no image panel, a button that does not exist, and a next: naming no step.
TEST(Lesson, EveryProblemOfAStepIsReported) {
  const std::string dir = test::SourceDir() + "/tests/data/lessons/bad";
  std::ifstream in(dir + "/25_images_without_panel.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string step = "    images: [assets/pic.png]\n";
  ASSERT_NE(text.find(step), std::string::npos);
  text.replace(
      text.find(step), step.size(), "    images: [assets/missing.png]\n    buttons: [next, nxet]\n    next: nowhere\n");
  std::vector<Problem> problems;
  ParseLesson(text, dir + "/every_problem.yaml", &problems);
  std::string all;
  for (const Problem& p : problems) all += "\n  " + p.ToString();
  auto reported = [&](const std::string& key, const std::string& message) {
    for (const Problem& p : problems) {
      if (p.where.key.find(key) != std::string::npos && p.message.find(message) != std::string::npos) return true;
    }
    return false;
  };
  EXPECT_TRUE(reported("images", "no image panel")) << all;
  EXPECT_TRUE(reported("images[0]", "missing.png")) << all;
  EXPECT_TRUE(reported("buttons[1]", "no button named 'nxet'")) << all;
  EXPECT_TRUE(reported("next", "no step with id 'nowhere'")) << all;
}

// Verified steps (issue #11): bins, parts that are assembled, and the kinds of evidence.
TEST(Lesson, StepsEndOnEvidenceOfPartsAtTheirPosesAndOfPicks) {
  const std::string dir = test::SourceDir() + "/tests/data/lessons/bad";
  const std::string text = R"(version: 1
meta: {title: Verified, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.3, 0.35], size_mm: [260, 200], text_mm: 13}
  buttons:
    - {name: next, action: next, centre: [0.1, 0.05], size_mm: [30, 30]}
  bins:
    - {name: caps, label: the left bin, centre: [-0.4, 0.05], size_mm: [140, 100], height_mm: 35}
    - {name: spares, centre: [0.4, 0.05], size_mm: [140, 100]}
parts:
  - {name: base, mesh: assets/part.glb, workbench_from_part: {translation: [0, 0.2, 0], rotation_deg: [0, 0, 90]}}
  - {name: cap, mesh: assets/part.glb, assembled: {relative_to: base, pose: {translation: [0.01, 0, 0.05]}}, bin: caps}
steps:
  - {id: one, title: Cap on, confirm: {part: cap, within_mm: 1.5, settle_s: 0.5}}
  - id: two
    title: Pick and turn
    confirm:
      all:
        - {pick: spares}
        - {part: cap, at: {relative_to: base, pose: {rotation_deg: [0, 0, 90]}}, within_deg: 5}
  - {id: three, title: Cap off, confirm: {any: [{absent: cap}, {part: cap, at: assembled}]}}
)";
  std::vector<Problem> problems;
  const Lesson l = ParseLesson(text, dir + "/verified.yaml", &problems);
  for (const Problem& p : problems) ADD_FAILURE() << p.ToString();
  ASSERT_EQ(l.bins.size(), 2u);
  EXPECT_EQ(l.bins[0].label, "the left bin");
  EXPECT_EQ(l.bins[1].label, "the bin spares") << "the default label";
  EXPECT_DOUBLE_EQ(l.bins[0].height_mm, 35);
  const Part* cap = l.FindPart("cap");
  ASSERT_TRUE(cap && cap->assembled);
  EXPECT_EQ(cap->bin, "caps");
  EXPECT_EQ(cap->assembled->relative_to, "base");
  // Its workbench pose: where the assembly puts it while the base stands where the lesson says.
  EXPECT_LT((cap->workbench_from_part.translation() - Eigen::Vector3d(0, 0.21, 0.05)).norm(), 1e-12);
  ASSERT_EQ(l.steps.size(), 3u);
  const Confirmation& c1 = l.steps[0].confirm;
  EXPECT_EQ(c1.kind, Confirmation::Kind::kEvidence);
  EXPECT_EQ(c1.evidence.kind, Evidence::Kind::kPart);
  EXPECT_EQ(c1.evidence.relative_to, "base");
  EXPECT_LT((c1.evidence.parent_from_part.translation() - Eigen::Vector3d(0.01, 0, 0.05)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(c1.evidence.within_mm, 1.5);
  EXPECT_DOUBLE_EQ(c1.evidence.within_deg, 3) << "the default";
  EXPECT_DOUBLE_EQ(c1.settle_s, 0.5);
  const Confirmation& c2 = l.steps[1].confirm;
  ASSERT_EQ(c2.evidence.kind, Evidence::Kind::kAll);
  ASSERT_EQ(c2.evidence.of.size(), 2u);
  EXPECT_EQ(c2.evidence.of[0].kind, Evidence::Kind::kPick);
  EXPECT_EQ(c2.evidence.of[0].bin, "spares");
  EXPECT_NEAR(c2.evidence.of[1].parent_from_part.AngleRad(), M_PI / 2, 1e-12);
  EXPECT_DOUBLE_EQ(c2.settle_s, 0.3) << "the default";
  const Evidence& e3 = l.steps[2].confirm.evidence;
  ASSERT_EQ(e3.kind, Evidence::Kind::kAny);
  EXPECT_EQ(e3.of[0].kind, Evidence::Kind::kAbsent);
  EXPECT_EQ(e3.of[0].part, "cap");
}

TEST(Lesson, LoadLessonOrThrowThrowsTheFirstError) {
  try {
    LoadLessonOrThrow(test::SourceDir() + "/tests/data/lessons/bad/31_next_unknown_step.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no step with id 'three'"), std::string::npos) << e.what();
  }
}

// The content hash a session log keeps (issue #14): the same for a copy of the lesson elsewhere,
// read by a relative or an absolute path; different when one byte of one asset changes.
TEST(Lesson, TheContentHashFollowsTheContentNotWhereItLies) {
  namespace fs = std::filesystem;
  const std::string copy = test::OutputDir() + "/hash_lesson";
  fs::remove_all(copy);
  fs::copy(fs::path(Demo()).parent_path(), copy, fs::copy_options::recursive);
  const std::string original = ContentHash(LoadLessonOrThrow(Demo()));
  EXPECT_EQ(original.size(), 16u);
  EXPECT_EQ(ContentHash(LoadLessonOrThrow(copy + "/lesson.yaml")), original);
  EXPECT_EQ(ContentHash(LoadLessonOrThrow(fs::relative(copy + "/lesson.yaml").string())), original);
  const Lesson l = LoadLessonOrThrow(copy + "/lesson.yaml");
  std::string image;
  for (const Step& s : l.steps)
    if (!s.images.empty()) image = s.images[0].path;
  ASSERT_FALSE(image.empty());
  {
    std::fstream f(image, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-1, std::ios::end);
    f.put('\x01');
  }
  EXPECT_NE(ContentHash(LoadLessonOrThrow(copy + "/lesson.yaml")), original);
}

// Units (issue #14): a step's model of a part's own mesh keeps the part's scale, and a mesh in
// millimetres read as metres is a warning, not "ok".
TEST(Lesson, ModelsKeepTheirPartsScaleAndMillimetreMeshesAreCaught) {
  const std::string dir = test::OutputDir() + "/units_lesson";
  fs::create_directories(dir);
  SaveGlb(dir + "/block_mm.glb", MakeMesh({MakeBox({80.0f, 60.0f, 30.0f})}));  // millimetres
  SaveGlb(dir + "/pin_mm.glb", MakeMesh({MakeBox({4.0f, 4.0f, 20.0f})}));
  std::ofstream(dir + "/lesson.yaml") << R"(version: 1
meta: {title: Units}
layout:
  panels:
    - {kind: text, centre: [0, 0], size_mm: [200, 100]}
  buttons:
    - {name: next, action: next, centre: [0.08, -0.062], size_mm: [30, 24]}
parts:
  - {name: block, mesh: block_mm.glb, scale: 0.001}
steps:
  - id: one
    title: One
    models:
      - {mesh: block_mm.glb, relative_to: block}
      - {mesh: pin_mm.glb, relative_to: block}
      - {mesh: pin_mm.glb, scale: 0.00001}
)";
  std::vector<Problem> problems;
  const Lesson l = LoadLesson(dir + "/lesson.yaml", &problems);
  ASSERT_FALSE(HasErrors(problems));
  ASSERT_EQ(l.steps.at(0).models.size(), 3u);
  EXPECT_DOUBLE_EQ(l.steps[0].models[0].scale, 0.001);  // the part's own mesh: the part's scale
  EXPECT_DOUBLE_EQ(l.steps[0].models[1].scale, 1.0);    // another mesh: metres unless it says
  CheckLesson(l, {}, &problems);
  std::string all;
  int large = 0, small = 0;
  for (const Problem& p : problems) {
    all += "\n  " + p.ToString();
    large += p.message.find("larger than a bench") != std::string::npos &&
             p.where.key.find("models[1]") != std::string::npos;
    small +=
        p.message.find("smaller than 2 mm") != std::string::npos && p.where.key.find("models[2]") != std::string::npos;
  }
  EXPECT_EQ(large, 1) << all;
  EXPECT_EQ(small, 1) << all;
  EXPECT_EQ(problems.size(), 3u) << all;  // the part and its own model are fine; no status panel
}

// A lesson written here: one text panel with non-ASCII text, seen straight from above by a
// camera with a known resolution, so the golden image shows the text itself.
std::string WriteTextLesson() {
  const std::string dir = test::OutputDir() + "/text_lesson";
  fs::create_directories(dir);
  std::ofstream(dir + "/lesson.yaml") << R"(version: 1
meta: {title: Text, language: de}
layout:
  panels:
    - {kind: text, centre: [0, 0], size_mm: [200, 100], text_mm: 9, title_mm: 12, color: [1, 1, 0.8]}
    - {kind: counter, centre: [0, 0.075], size_mm: [200, 20], text_mm: 10}
  buttons:
    - {name: next, action: next, centre: [0.08, -0.062], size_mm: [30, 24]}
steps:
  - id: one
    title: "Zahnräder prüfen – Шестерни – Γρανάζια"
    text: |
      Ölstand prüfen: 0,5 l ± 5 %. Schrauben M5 × 12 mit 4,5 N·m anziehen.

      Проверьте зубья шестерни. Ελέγξτε τα δόντια. Ça tourne ?
)";
  return dir + "/lesson.yaml";
}

View TopDown(int width, int height, double px_per_mm) {
  View v;
  v.intrinsics.width = width;
  v.intrinsics.height = height;
  v.intrinsics.fx = v.intrinsics.fy = px_per_mm * 1000.0;  // at 1 m
  v.intrinsics.cx = width / 2.0 - 0.5;
  v.intrinsics.cy = height / 2.0 - 0.5;
  v.camera_from_workbench = LookAt({0, 0, 1.0}, {0, 0, 0}, {0, 1, 0}).Inverse();
  v.clip = {0.1, 3.0};
  return v;
}

TEST(LessonGolden, TextPanelWithNonAsciiText) {
  const Lesson l = LoadLessonOrThrow(WriteTextLesson());
  const View view = TopDown(480, 360, 2.2);
  LessonComposer composer(l, view);
  const LessonComposer::TextReport r = composer.CheckText(0);
  EXPECT_EQ(r.lines_cut, 0);
  EXPECT_TRUE(r.missing_glyphs.empty());
  EXPECT_NEAR(r.body_em_px, 9 * 2.2, 0.5);
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  StepState state;
  state.button_progress["next"] = 0.5;
  const Image img = renderer.Render(composer.Compose(state), view);
  EXPECT_TRUE(test::MatchesGolden(img, "lesson_text_panel"));
}

TEST(LessonGolden, DemoStepPreviewFromTheSimProjector) {
  const Lesson l = LoadLessonOrThrow(Demo());
  const View view = SimProjector();
  LessonComposer composer(l, view);
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  StepState state;
  state.step = 1;  // bearing: text, image, video frame, arrow, blinking model (visible at t = 0)
  state.video_s = 3.0;
  state.video_fraction = 0.5;
  state.video_playing = true;
  const Image img = renderer.Render(composer.Compose(state), view);
  EXPECT_TRUE(test::MatchesGolden(img, "lesson_demo_step2"));
}

TEST(LessonComposer, PanelsAreRasterisedAtTheProjectorsResolution) {
  const Lesson l = LoadLessonOrThrow(Demo());
  const View view = SimProjector();
  LessonComposer composer(l, view);
  // The demo projector is about 1.1 m from the bench and 1520 px across ~1 m: about 1.3 px/mm.
  const double d = composer.PixelsPerMm(l.panels[1].placement);
  EXPECT_GT(d, 1.0);
  EXPECT_LT(d, 1.8);
  // Nearer the projector, more pixels per millimetre.
  Placement near = l.panels[1].placement, far = near;
  near.workbench_from_panel = Pose(Eigen::Quaterniond::Identity(), {0, 0.02, 0});
  far.workbench_from_panel = Pose(Eigen::Quaterniond::Identity(), {0, 0.7, 0});
  EXPECT_GT(composer.PixelsPerMm(near), composer.PixelsPerMm(far));
}

TEST(LessonComposer, ContentOnALostPartIsHidden) {
  const Lesson l = LoadLessonOrThrow(Demo());
  LessonComposer composer(l, SimProjector());
  StepState s;
  s.step = static_cast<int>(l.steps.size()) - 1;  // inspection: the outline on the housing
  auto count_models = [](const Scene& scene) {
    int n = 0;
    for (const SceneObject& o : scene.objects) n += o.name.rfind("model/", 0) == 0;
    return n;
  };
  EXPECT_EQ(count_models(composer.Compose(s)), 1);
  s.parts_lost.insert("housing");
  EXPECT_EQ(count_models(composer.Compose(s)), 0);
  // A tracked pose moves it.
  s.parts_lost.clear();
  s.part_poses["housing"] = Pose(Eigen::Quaterniond::Identity(), {0.1, 0.3, 0});
  for (const SceneObject& o : composer.Compose(s).objects) {
    if (o.name == "model/0") {
      EXPECT_NEAR(o.workbench_from_object.translation().x(), 0.1, 1e-12);
    }
  }
}

// An ASCII STL of a primitive, in whatever unit its positions are.
void SaveStl(const std::string& path, const MeshPrimitive& p) {
  std::ofstream out(path);
  out << "solid part\n";
  for (size_t i = 0; i + 2 < p.indices.size(); i += 3) {
    const Eigen::Vector3f a = p.positions[p.indices[i]], b = p.positions[p.indices[i + 1]],
                          c = p.positions[p.indices[i + 2]];
    const Eigen::Vector3f n = (b - a).cross(c - a).normalized();
    out << " facet normal " << n.x() << ' ' << n.y() << ' ' << n.z() << "\n  outer loop\n";
    for (const Eigen::Vector3f& v : {a, b, c}) out << "   vertex " << v.x() << ' ' << v.y() << ' ' << v.z() << "\n";
    out << "  endloop\n endfacet\n";
  }
  out << "endsolid part\n";
}

// The same lesson twice: `units: mm` with a millimetre STL part, and in metres with the part's
// scale given. `u` is the unit of the first.
std::string UnitsLesson(bool mm) {
  const double u = mm ? 1000.0 : 1.0;
  auto v = [&](double x, double y, double z) {
    std::ostringstream os;
    os << "[" << x * u << ", " << y * u << ", " << z * u << "]";
    return os.str();
  };
  std::ostringstream os;
  os << "version: 1\nmeta: {title: Units}\n"
     << (mm ? "units: mm\n" : "") << R"(layout:
  panels:
    - {kind: text, centre: )"
     << v(-0.1, 0.06, 0) << R"(, size_mm: [90, 50]}
    - {kind: status, centre: )"
     << v(-0.1, -0.08, 0) << R"(, size_mm: [90, 20]}
  buttons:
    - {name: next, action: next, centre: )"
     << v(0.12, -0.09, 0) << R"(, size_mm: [30, 24]}
parts:
  - {name: block, mesh: block_mm.stl)"
     << (mm ? "" : ", scale: 0.001") << ", workbench_from_part: {translation: " << v(0.04, 0.03, 0.015) << R"(}}
steps:
  - id: one
    title: One
    models:
      - {mesh: block_mm.stl, relative_to: block, shading: unlit, color: [1, 0, 1]}
    highlights:
      - {kind: box, relative_to: block, pose: {translation: )"
     << v(0, 0, 0.02) << R"(}, size_mm: [90, 70, 0], color: [1, 1, 0]}
      - {kind: arrow, from: )"
     << v(-0.1, -0.02, 0) << ", to: " << v(-0.01, 0.02, 0) << R"(}
)";
  return os.str();
}

// Units (docs/lessons.md): a lesson in millimetres draws what the same lesson in metres draws,
// and its millimetre part lands where the projection of its true size and place says.
TEST(Lesson, AMillimetreLessonPreviewsLikeItsTwinInMetres) {
  const std::string dir = test::OutputDir() + "/mm_lesson";
  fs::create_directories(dir);
  SaveStl(dir + "/block_mm.stl", MakeBox({80.0f, 60.0f, 30.0f}));
  std::ofstream(dir + "/lesson_mm.yaml") << UnitsLesson(true);
  std::ofstream(dir + "/lesson_m.yaml") << UnitsLesson(false);
  const View view = TopDown(640, 480, 2.0);  // 1 m above the origin, 2 px per mm there
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  Image images[2];
  for (int i = 0; i < 2; ++i) {
    std::vector<Problem> problems;
    const Lesson l = LoadLesson(dir + (i == 0 ? "/lesson_mm.yaml" : "/lesson_m.yaml"), &problems);
    CheckLesson(l, {&view}, &problems);
    for (const Problem& p : problems) ADD_FAILURE() << p.ToString();
    ASSERT_FALSE(HasErrors(problems));
    EXPECT_DOUBLE_EQ(l.units_m, i == 0 ? 0.001 : 1.0);
    EXPECT_DOUBLE_EQ(l.steps.at(0).models.at(0).scale, 0.001);  // an STL in a mm lesson: millimetres
    LessonComposer composer(l, view);
    images[i] = renderer.Render(composer.Compose(StepState{}), view);
    SavePng(dir + (i == 0 ? "/preview_mm.png" : "/preview_m.png"), images[i]);
  }
  // The two pictures agree (positions differ only by rounding of a millimetre into metres).
  int differing = 0;
  for (size_t k = 0; k < images[0].rgba.size(); ++k) differing += std::abs(images[0].rgba[k] - images[1].rgba[k]) > 40;
  EXPECT_LT(differing, 20) << "of " << images[0].rgba.size() / 4 << " pixels";
  // The magenta block: its top face (80 x 60 mm, 30 mm above the bench) seen from 1 m at 2 px/mm
  // is 80 * 2 / 0.97 = 165 px wide, centred where (40, 30) mm projects.
  int x0 = 1 << 30, x1 = -1, y0 = 1 << 30, y1 = -1;
  for (int y = 0; y < images[0].height; ++y) {
    for (int x = 0; x < images[0].width; ++x) {
      const uint8_t* p = images[0].at(x, y);
      if (p[0] > 200 && p[1] < 60 && p[2] > 200)
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  }
  ASSERT_GE(x1, 0) << "no magenta block in " << dir << "/preview_mm.png";
  const Eigen::Vector2d centre =
      view.intrinsics.Project(view.camera_from_workbench * Eigen::Vector3d(0.04, 0.03, 0.03));
  EXPECT_NEAR((x0 + x1) / 2.0, centre.x(), 3);
  EXPECT_NEAR((y0 + y1) / 2.0, centre.y(), 3);
  EXPECT_NEAR(x1 - x0 + 1, 80 * 2 / 0.97, 4);
  EXPECT_NEAR(y1 - y0 + 1, 60 * 2 / 0.97, 4);
}

// What `sar author check --rig` warns about, without refusing: content off the projector's
// image, buttons outside the depth sensor's view, no status panel, positions in millimetres in a
// lesson in metres.
std::string WriteWarningsLesson() {
  const std::string dir = test::OutputDir() + "/warn_lesson";
  fs::create_directories(dir);
  std::ofstream(dir + "/lesson.yaml") << R"(version: 1
meta: {title: Warnings}
layout:
  panels:
    - {kind: text, centre: [0, 0.3], size_mm: [200, 100]}
    - {kind: image, centre: [2.5, 0.3], size_mm: [200, 100]}
  buttons:
    - {name: next, action: next, centre: [0.1, 0.15], size_mm: [30, 24]}
    - {name: previous, action: previous, centre: [-0.1, 0.63], size_mm: [30, 24]}
steps:
  - id: one
    title: One
    highlights:
      - {kind: box, pose: {translation: [0, 0.3, 0]}, size_mm: [40, 40, 10]}
      - {kind: arrow, from: [0, 0.3, 0], to: [0, 2.0, 0]}
  - id: two
    title: Two
    highlights:
      - {kind: box, pose: {translation: [120, 300, 0]}, size_mm: [40, 40, 10]}
)";
  return dir + "/lesson.yaml";
}

TEST(Lesson, TheCheckWarnsAboutContentTheRigCannotShowOrSee) {
  std::vector<Problem> problems;
  const Lesson l = LoadLesson(WriteWarningsLesson(), &problems);
  const rig::Rig rig = rig::LoadRig("sim");
  const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
  CheckLesson(l, {&projector, &depth}, &problems);
  EXPECT_FALSE(HasErrors(problems));
  std::map<std::string, std::string> found;  // key -> message
  std::string all;
  for (const Problem& p : problems) {
    all += "\n  " + p.ToString();
    EXPECT_EQ(p.severity, Problem::Severity::kWarning) << p.ToString();
    found[p.where.key] += p.message + " | ";
  }
  auto has = [&](const std::string& key, const std::string& text) {
    return found.count(key) && found.at(key).find(text) != std::string::npos;
  };
  EXPECT_TRUE(has("layout.panels", "no status panel")) << all;
  EXPECT_TRUE(has("layout.panels[1]", "outside the projector's image")) << all;
  EXPECT_TRUE(has("layout.buttons[1]", "depth sensor's view")) << all;
  EXPECT_FALSE(found.count("layout.buttons[0]")) << all;
  EXPECT_FALSE(found.count("steps[0].highlights[0]")) << all;
  EXPECT_TRUE(has("steps[0].highlights[1]", "partly outside the projector's image")) << all;
  EXPECT_TRUE(has("steps[1].highlights[0].pose.translation", "units: mm")) << all;
  EXPECT_TRUE(has("steps[1].highlights[0]", "outside the projector's image")) << all;
}

// `sar author preview --top`: the bench from above, to scale, with the devices' coverage, and
// what the rig cannot show or see marked.
TEST(TopView, DrawsTheBenchToScaleWithCoverageAndMarks) {
  const rig::Rig rig = rig::LoadRig("sim");
  const View projector = rig::ProjectorView(rig), depth = rig::DepthView(rig);
  auto platform = gfx::CreatePlatform();
  SceneRenderer renderer(*platform);
  auto count = [](const Image& img, const Eigen::Vector3i& rgb) {
    int n = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        n += (Eigen::Vector3i(img.at(x, y)[0], img.at(x, y)[1], img.at(x, y)[2]) - rgb).cwiseAbs().maxCoeff() <= 2;
    return n;
  };
  {
    const Lesson l = LoadLessonOrThrow(Demo());
    LessonComposer composer(l, projector);
    TopViewReport report;
    const Image img = RenderTopView(composer, l, StepState{}, {&projector, &depth}, renderer, {}, &report);
    SavePng(test::OutputDir() + "/top_view_demo.png", img);
    EXPECT_TRUE(report.marked.empty());
    EXPECT_DOUBLE_EQ(report.px_per_mm, 1.0);
    EXPECT_NEAR(img.width, report.shown_m.sizes().x() * 1000, 1.0);
    // A bench point's pixel, from the area shown and the scale alone.
    auto px = [&](double x, double y) {
      const int u = static_cast<int>(std::lround((x - report.shown_m.min().x()) * 1000 - 0.5));
      const int v = static_cast<int>(std::lround((report.shown_m.max().y() - y) * 1000 - 0.5));
      return img.at(u, v);
    };
    // The axes: red along +x, green along +y, 100 mm long from the origin.
    EXPECT_GT(px(0.05, 0)[0], 200);
    EXPECT_LT(px(0.05, 0)[1], 120);
    EXPECT_GT(px(0, 0.05)[1], 200);
    EXPECT_LT(px(0, 0.05)[0], 120);
    // The housing at its fixture pose (0, 0.2), turned 20 degrees: lit grey, not the bench.
    const uint8_t* housing = px(-0.03, 0.2);
    EXPECT_GT(housing[0], 60);
    EXPECT_NEAR(housing[0], housing[2], 30);
    // The grid: a 100 mm line at x = -0.4 where nothing is drawn, a 10 mm line at x = -0.41; none at
    // x = -0.405.
    EXPECT_EQ(px(-0.4, 0.035)[0], 72);
    EXPECT_EQ(px(-0.41, 0.035)[0], 34);
    EXPECT_EQ(px(-0.405, 0.035)[0], 0);
    // Both footprints are drawn.
    EXPECT_GT(count(img, {0, 200, 255}), 2000);
    EXPECT_GT(count(img, {255, 150, 0}), 1000);
  }
  {
    const Lesson l = LoadLessonOrThrow(WriteWarningsLesson());
    LessonComposer composer(l, projector);
    TopViewReport report;
    const Image img = RenderTopView(composer, l, StepState{}, {&projector, &depth}, renderer, {}, &report);
    SavePng(test::OutputDir() + "/top_view_warnings.png", img);
    std::string all;
    for (const std::string& m : report.marked) all += "\n  " + m;
    auto marked = [&](const std::string& s) { return all.find(s) != std::string::npos; };
    EXPECT_TRUE(marked("panel 'image': off the projector's image")) << all;
    EXPECT_TRUE(marked("button 'previous': outside the depth sensor's view")) << all;
    EXPECT_TRUE(marked("highlight 2: off the projector's image")) << all;
    EXPECT_FALSE(marked("button 'next'")) << all;
    EXPECT_FALSE(marked("highlight 1:")) << all;
    EXPECT_GT(count(img, {255, 40, 40}), 500);
  }
}

}  // namespace
}  // namespace sar::lesson
