// STEP and IGES import, checked against Open CASCADE itself: shapes built here with OCCT's
// primitives (whose true surfaces are known in closed form), assemblies written with OCCT's XDE
// writer, and OCCT's own reading of real files (BRepGProp, BRepBndLib) on the original B-reps.
#include "sar/assets/cad.h"

#include <gtest/gtest.h>

#include <BRepBndLib.hxx>
#include <BRepBuilderAPI_MakeEdge.hxx>
#include <BRepBuilderAPI_MakeFace.hxx>
#include <BRepGProp.hxx>
#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <BRepPrimAPI_MakeSphere.hxx>
#include <BRepPrimAPI_MakeTorus.hxx>
#include <BRep_Builder.hxx>
#include <Bnd_Box.hxx>
#include <GProp_GProps.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Quantity_Color.hxx>
#include <STEPCAFControl_Writer.hxx>
#include <STEPControl_Reader.hxx>
#include <STEPControl_Writer.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <TopoDS_Compound.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_ColorTool.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <gp_Pln.hxx>
#include <map>
#include <set>

#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "test_support.h"

namespace sar {
namespace {

const std::string kOcctData = "/usr/share/opencascade/data";

std::string Out(const std::string& name) {
  const std::string dir = test::OutputDir() + "/cad";
  std::filesystem::create_directories(dir);
  return dir + "/" + name;
}

// Open CASCADE's writers print their statistics through the default messenger: not here.
const bool kQuiet = [] {
  Message::DefaultMessenger()->ChangePrinters().Clear();
  return true;
}();

CadOptions Fresh(double deviation_mm = 0.1) {
  CadOptions o;
  o.deviation_mm = deviation_mm;
  o.use_cache = false;
  return o;
}

void WriteStep(const TopoDS_Shape& shape, const std::string& path, const char* unit = "MM") {
  Interface_Static::SetCVal("write.step.unit", unit);
  STEPControl_Writer writer;
  ASSERT_EQ(writer.Transfer(shape, STEPControl_AsIs), IFSelect_RetDone);
  ASSERT_EQ(writer.Write(path.c_str()), IFSelect_RetDone);
  Interface_Static::SetCVal("write.step.unit", "MM");
}

std::string ErrorOf(const std::string& path, const CadOptions& options = Fresh()) {
  try {
    LoadCad(path, options);
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().file, path);
    return e.message();
  }
  return "";
}

// Every triangle sampled on a barycentric grid; the largest distance to the true surface.
template <typename Distance>
double MaxDeviation(const Mesh& mesh, Distance distance) {
  double worst = 0;
  for (const MeshPrimitive& p : mesh.primitives)
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      const Eigen::Vector3d a = p.positions[p.indices[t]].cast<double>(),
                            b = p.positions[p.indices[t + 1]].cast<double>(),
                            c = p.positions[p.indices[t + 2]].cast<double>();
      constexpr int kSteps = 8;
      for (int i = 0; i <= kSteps; ++i)
        for (int j = 0; i + j <= kSteps; ++j) {
          const double u = 1.0 * i / kSteps, v = 1.0 * j / kSteps;
          worst = std::max(worst, std::abs(distance((1 - u - v) * a + u * b + v * c)));
        }
    }
  return worst;
}

// Welds by exact position and counts the triangles on each edge: closed when every edge has two.
bool Watertight(const Mesh& mesh) {
  std::map<std::array<float, 3>, uint32_t> ids;
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (const MeshPrimitive& p : mesh.primitives) {
    std::vector<uint32_t> id(p.positions.size());
    for (size_t i = 0; i < p.positions.size(); ++i)
      id[i] = ids.try_emplace({p.positions[i].x(), p.positions[i].y(), p.positions[i].z()},
                              static_cast<uint32_t>(ids.size()))
                  .first->second;
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      const uint32_t v[3] = {id[p.indices[t]], id[p.indices[t + 1]], id[p.indices[t + 2]]};
      if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;
      for (int e = 0; e < 3; ++e) ++edges[{std::min(v[e], v[(e + 1) % 3]), std::max(v[e], v[(e + 1) % 3])}];
    }
  }
  return !edges.empty() && std::all_of(edges.begin(), edges.end(), [](const auto& e) { return e.second == 2; });
}

// The volume and centroid of a closed mesh (divergence theorem), metres.
std::pair<double, Eigen::Vector3d> VolumeCentroid(const Mesh& mesh) {
  double volume = 0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (const MeshPrimitive& p : mesh.primitives)
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      const Eigen::Vector3d a = p.positions[p.indices[t]].cast<double>(),
                            b = p.positions[p.indices[t + 1]].cast<double>(),
                            c = p.positions[p.indices[t + 2]].cast<double>();
      const double v = a.dot(b.cross(c)) / 6;
      volume += v;
      moment += v * (a + b + c) / 4;
    }
  return {volume, moment / volume};
}

Eigen::Vector3d Centroid(const TopoDS_Shape& shape) {
  GProp_GProps props;
  BRepGProp::VolumeProperties(shape, props);
  const gp_Pnt c = props.CentreOfMass();
  return Eigen::Vector3d(c.X(), c.Y(), c.Z()) / 1000;  // mm -> m
}

TEST(Cad, TessellationLiesWithinTheDeviationOfTheTrueSurfaceAndIsClosed) {
  // A cylinder r 20 h 40, a sphere r 25, a torus 30 / 8 (mm), about the origin.
  const std::string cylinder = Out("cylinder.step"), sphere = Out("sphere.step"), torus = Out("torus.step");
  WriteStep(BRepPrimAPI_MakeCylinder(20, 40).Shape(), cylinder);
  WriteStep(BRepPrimAPI_MakeSphere(25).Shape(), sphere);
  WriteStep(BRepPrimAPI_MakeTorus(30, 8).Shape(), torus);
  struct Case {
    std::string path;
    std::function<double(const Eigen::Vector3d&)> distance;  // metres
    double volume, area;                                     // m^3 and m^2, in closed form
  };
  const std::vector<Case> cases = {
      {cylinder,
       [](const Eigen::Vector3d& p) {
         // The nearest of the side and the two caps, for a point on (or near) the surface.
         const double side = std::abs(std::hypot(p.x(), p.y()) - 0.020);
         const double cap = std::min(std::abs(p.z()), std::abs(p.z() - 0.040));
         return std::min(side, cap);
       },
       M_PI * 0.020 * 0.020 * 0.040,
       2 * M_PI * 0.020 * 0.040 + 2 * M_PI * 0.020 * 0.020},
      {sphere,
       [](const Eigen::Vector3d& p) { return p.norm() - 0.025; },
       4.0 / 3 * M_PI * std::pow(0.025, 3),
       4 * M_PI * 0.025 * 0.025},
      {torus,
       [](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.y()) - 0.030, p.z()) - 0.008; },
       2 * M_PI * M_PI * 0.030 * 0.008 * 0.008,
       4 * M_PI * M_PI * 0.030 * 0.008},
  };
  std::map<std::string, size_t> fine;  // triangles at 0.1 mm
  size_t fine_total = 0;
  for (double deviation_mm : {0.1, 0.5}) {
    size_t total = 0;
    for (const Case& c : cases) {
      const CadAssembly a = LoadCad(c.path, Fresh(deviation_mm));
      ASSERT_EQ(a.Leaves().size(), 1u);
      const CadShape& s = a.shapes.at(0);
      const Mesh mesh = a.Flatten();
      const double worst = MaxDeviation(mesh, c.distance);
      std::cout << "[ figures  ] " << std::filesystem::path(c.path).stem().string() << " at " << deviation_mm
                << " mm: " << mesh.TriangleCount() << " triangles, largest distance to the true surface "
                << worst * 1000 << " mm (measured by the importer " << s.deviation_mm << " mm), closed " << s.closed
                << "\n";
      // Within the deviation asked for (float rounding of metres: 10 nm), and the importer's own
      // measure of it (four points a triangle) near the true one (45 points a triangle here).
      EXPECT_LE(worst, deviation_mm / 1000 + 1e-8) << c.path;
      EXPECT_GE(s.deviation_mm, 0.8 * worst * 1000) << c.path;
      EXPECT_LE(s.deviation_mm, deviation_mm) << c.path;
      // A coarser deviation gives no more triangles (the angle may decide: the cylinder's 15
      // degrees a facet), and fewer in all (below).
      if (deviation_mm > 0.1) {
        EXPECT_LE(mesh.TriangleCount(), fine.at(c.path)) << c.path;
      }
      fine[c.path] = mesh.TriangleCount();
      EXPECT_TRUE(s.closed) << c.path;
      EXPECT_TRUE(Watertight(mesh)) << c.path;
      EXPECT_EQ(s.solids, 1);
      // The mesh's volume against the solid's, in closed form: closed, wound outwards, and
      // nowhere farther from the surface than the deviation, it is off by less than the
      // surface's area times the deviation.
      const auto [volume, centroid] = VolumeCentroid(mesh);
      EXPECT_GT(volume, 0) << "wound inside out: " << c.path;
      EXPECT_NEAR(volume, c.volume, c.area * deviation_mm / 1000) << c.path;
      for (const auto& p : mesh.primitives)
        for (const auto& n : p.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-4f);
      total += mesh.TriangleCount();
    }
    EXPECT_GT(total, 100u);
    if (deviation_mm > 0.1) {
      EXPECT_LT(total, fine_total);
    }
    fine_total = total;
  }
}

// A plate, two pins (one part placed twice) and a sub-assembly, with names and colours.
struct Built {
  std::string path;
  std::map<std::string, TopoDS_Shape> placed;  ///< instance name -> the part where the assembly holds it
  std::map<std::string, Eigen::Vector3f> color;
};

Built BuildAssembly() {
  Built out;
  out.path = Out("fixture_assembly.step");
  Handle(TDocStd_Document) doc;
  XCAFApp_Application::GetApplication()->NewDocument("MDTV-XCAF", doc);
  Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
  Handle(XCAFDoc_ColorTool) ct = XCAFDoc_DocumentTool::ColorTool(doc->Main());
  const TopoDS_Shape plate = BRepPrimAPI_MakeBox(100, 60, 10).Shape();
  const TopoDS_Shape pin = BRepPrimAPI_MakeCylinder(5, 30).Shape();
  const TopoDS_Shape clip = BRepPrimAPI_MakeBox(20, 8, 4).Shape();
  const TDF_Label top = st->NewShape();
  TDataStd_Name::Set(top, "fixture");
  const TDF_Label plate_l = st->AddShape(plate, false);
  TDataStd_Name::Set(plate_l, "base_plate");
  ct->SetColor(plate_l, Quantity_Color(0.1, 0.2, 0.8, Quantity_TOC_RGB), XCAFDoc_ColorSurf);
  const TDF_Label pin_l = st->AddShape(pin, false);
  TDataStd_Name::Set(pin_l, "pin");
  ct->SetColor(pin_l, Quantity_Color(0.8, 0.7, 0.1, Quantity_TOC_RGB), XCAFDoc_ColorSurf);
  const TDF_Label clip_l = st->AddShape(clip, false);
  TDataStd_Name::Set(clip_l, "clip");
  auto place = [&](const TDF_Label& parent, const TDF_Label& part, const gp_Trsf& t, const char* name) {
    const TDF_Label c = st->AddComponent(parent, part, TopLoc_Location(t));
    TDataStd_Name::Set(c, name);
    return c;
  };
  // Every instance placed off the identity: Open CASCADE's own STEP writer leaves the name out
  // of an instance placed at the identity, and the reader then names it after its product.
  gp_Trsf p0;
  p0.SetTranslation(gp_Vec(-5, 0, 0));
  place(top, plate_l, p0, "plate");
  gp_Trsf a, b;
  a.SetTranslation(gp_Vec(20, 30, 10));
  b.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)), M_PI / 2);  // lying along -y
  b.SetTranslationPart(gp_Vec(80, 45, 15));
  place(top, pin_l, a, "pin_left");
  place(top, pin_l, b, "pin_right");
  // A sub-assembly: two clips, itself turned 30 degrees about z and raised onto the plate.
  const TDF_Label sub = st->NewShape();
  TDataStd_Name::Set(sub, "clip_pair");
  gp_Trsf c1, c2, s;
  c1.SetTranslation(gp_Vec(0, 2, 0));
  c2.SetTranslation(gp_Vec(0, 20, 0));
  place(sub, clip_l, c1, "clip_a");
  place(sub, clip_l, c2, "clip_b");
  s.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), M_PI / 6);
  s.SetTranslationPart(gp_Vec(40, 5, 10));
  place(top, sub, s, "clips");
  st->UpdateAssemblies();
  STEPCAFControl_Writer writer;
  writer.SetNameMode(true);
  writer.SetColorMode(true);
  EXPECT_TRUE(writer.Transfer(doc, STEPControl_AsIs));
  EXPECT_EQ(writer.Write(out.path.c_str()), IFSelect_RetDone);
  out.placed["plate"] = plate.Moved(TopLoc_Location(p0));
  out.placed["pin_left"] = pin.Moved(TopLoc_Location(a));
  out.placed["pin_right"] = pin.Moved(TopLoc_Location(b));
  out.placed["clip_a"] = clip.Moved(TopLoc_Location(s * c1));
  out.placed["clip_b"] = clip.Moved(TopLoc_Location(s * c2));
  out.color["plate"] = {0.1f, 0.2f, 0.8f};
  out.color["pin_left"] = out.color["pin_right"] = {0.8f, 0.7f, 0.1f};
  return out;
}

TEST(Cad, AssemblyTreeNamesColoursAndPlacementsAgreeWithTheShapesWritten) {
  const Built built = BuildAssembly();
  const CadAssembly a = LoadCad(built.path, Fresh());
  EXPECT_EQ(a.format, "STEP");
  EXPECT_NEAR(a.unit_m, 0.001, 1e-12) << a.unit;
  const std::vector<int> leaves = a.Leaves();
  ASSERT_EQ(leaves.size(), 5u);
  std::set<std::string> paths;
  for (int leaf : leaves) paths.insert(a.Path(leaf));
  EXPECT_EQ(
      paths,
      (std::set<std::string>{
          "fixture/plate", "fixture/pin_left", "fixture/pin_right", "fixture/clips/clip_a", "fixture/clips/clip_b"}));
  // The pin is one part placed twice: one shape, two instances.
  EXPECT_EQ(a.shapes.size(), 3u);
  Eigen::AlignedBox3d ours;
  for (int leaf : leaves) {
    const CadNode& n = a.nodes[static_cast<size_t>(leaf)];
    const TopoDS_Shape& truth = built.placed.at(n.name);
    Mesh part = a.PartMesh(leaf);
    for (auto& p : part.primitives)
      for (auto& q : p.positions) q = (n.assembly_from_node * q.cast<double>()).cast<float>();
    const auto [volume, centroid] = VolumeCentroid(part);
    const Eigen::Vector3d expected = Centroid(truth);
    std::cout << "[ figures  ] " << a.Path(leaf) << ": centroid off OCCT's (BRepGProp) by "
              << (centroid - expected).norm() * 1000 << " mm\n";
    EXPECT_LT((centroid - expected).norm(), 0.05e-3) << a.Path(leaf);
    if (built.color.count(n.name)) {
      EXPECT_TRUE(n.has_color) << n.name;
      EXPECT_LT((n.color.head<3>() - built.color.at(n.name)).norm(), 0.02f) << n.name;
    }
    ours.extend(part.Bounds().cast<double>());
  }
  const Mesh flat = a.Flatten();
  EXPECT_LT((flat.Bounds().min().cast<double>() - ours.min()).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_LT((flat.Bounds().max().cast<double>() - ours.max()).cwiseAbs().maxCoeff(), 1e-7);
  // The assembly's box against OCCT's, built from the B-reps (not from a tessellation).
  TopoDS_Compound all;
  BRep_Builder builder;
  builder.MakeCompound(all);
  for (const auto& [name, shape] : built.placed) builder.Add(all, shape);
  Bnd_Box box;
  BRepBndLib::AddOptimal(all, box, false, false);
  double x0, y0, z0, x1, y1, z1;
  box.Get(x0, y0, z0, x1, y1, z1);
  EXPECT_LT((ours.min() - Eigen::Vector3d(x0, y0, z0) / 1000).cwiseAbs().maxCoeff(), 0.11e-3);
  EXPECT_LT((ours.max() - Eigen::Vector3d(x1, y1, z1) / 1000).cwiseAbs().maxCoeff(), 0.11e-3);
}

TEST(Cad, RealFilesFromOcctMiscAgreeWithOcctsOwnReading) {
  for (const char* name : {"step/linkrods.step", "step/screw.step"}) {
    const std::string path = kOcctData + "/" + name;
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "occt-misc is not installed (./setup.sh)";
    const auto t0 = std::chrono::steady_clock::now();
    const CadAssembly a = LoadCad(path, Fresh());
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // OCCT's own reading, by the plain STEP reader (no XDE): the one shape of the file.
    STEPControl_Reader reader;
    ASSERT_EQ(reader.ReadFile(path.c_str()), IFSelect_RetDone);
    reader.TransferRoots();
    const TopoDS_Shape truth = reader.OneShape();
    const Mesh mesh = a.Flatten();
    const auto [volume, centroid] = VolumeCentroid(mesh);
    GProp_GProps props;
    BRepGProp::VolumeProperties(truth, props);
    std::cout << "[ figures  ] " << name << ": " << a.Leaves().size() << " part(s), " << mesh.TriangleCount()
              << " triangles in " << s << " s (read " << a.read_s << " s, tessellate " << a.mesh_s << " s); unit '"
              << a.unit << "'; volume " << volume * 1e9 << " mm3 against OCCT's " << props.Mass()
              << "; centroid off by " << (centroid - Centroid(truth)).norm() * 1000 << " mm\n";
    EXPECT_LT((centroid - Centroid(truth)).norm(), 0.05e-3) << name;
    EXPECT_NEAR(volume * 1e9, props.Mass(), 0.01 * props.Mass()) << name;
    for (const CadShape& shape : a.shapes) EXPECT_TRUE(shape.closed) << name;
    // LoadMesh reads it the same way, in metres.
    EXPECT_EQ(LoadMesh(path).TriangleCount(), mesh.TriangleCount());
    EXPECT_TRUE(MeshFileHasUnit(path));
  }
}

// occt-misc's bearing.iges: surfaces (no solid), 0.1 mm across in the millimetres it says. A mesh
// with a warning that the unit looks wrong; in metres, a 101 x 122 x 31 mm bearing.
TEST(Cad, AnIgesFileOfSurfacesInAUnitThatLooksWrong) {
  const std::string path = kOcctData + "/iges/bearing.iges";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "occt-misc is not installed (./setup.sh)";
  const CadAssembly as_said = LoadCad(path, Fresh());
  EXPECT_EQ(as_said.format, "IGES");
  ASSERT_FALSE(as_said.warnings.empty());
  EXPECT_NE(as_said.warnings.back().find("is its unit"), std::string::npos) << as_said.warnings.back();
  CadOptions metres = Fresh();
  metres.unit_m = 1.0;
  metres.deviation_mm = 1.0;  // a 12 cm part: at 0.1 mm it is 2.4 million triangles and 18 s
  const CadAssembly a = LoadCad(path, metres);
  const Eigen::Vector3f size = a.Flatten().Bounds().sizes();
  std::cout << "[ figures  ] bearing.iges in metres: " << size.transpose() * 1000 << " mm, " << a.TriangleCount()
            << " triangles\n";
  EXPECT_NEAR(size.x(), 0.101f, 0.001f);
  EXPECT_NEAR(size.y(), 0.122f, 0.001f);
  for (const std::string& w : a.warnings) EXPECT_EQ(w.find("is its unit"), std::string::npos) << w;
  for (const CadShape& s : a.shapes) EXPECT_EQ(s.solids, 0);
}

// The timing figure: linkrods.step at 0.1 and 0.5 mm, read fresh (no cache).
TEST(Cad, LinkrodsImportTimeAndTrianglesAtTwoDeviations) {
  const std::string path = kOcctData + "/step/linkrods.step";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "occt-misc is not installed (./setup.sh)";
  size_t fine = 0;
  for (double deviation_mm : {0.1, 0.5}) {
    const auto t0 = std::chrono::steady_clock::now();
    const CadAssembly a = LoadCad(path, Fresh(deviation_mm));
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cout << "[ figures  ] linkrods.step at " << deviation_mm << " mm: " << a.TriangleCount()
              << " triangles, imported in " << s << " s (read " << a.read_s << " s, tessellated " << a.mesh_s
              << " s), largest deviation measured " << a.shapes.at(0).deviation_mm << " mm\n";
    EXPECT_LE(a.shapes.at(0).deviation_mm, deviation_mm);
    if (fine > 0) {
      EXPECT_LE(a.TriangleCount(), fine);
    }
    fine = a.TriangleCount();
  }
}

TEST(Cad, UnitsTheFileSaysAndAUnitGivenForAWrongOne) {
  // A 1 x 2 x 3 inch block written in inches: 25.4 x 50.8 x 76.2 mm.
  const std::string inch = Out("block_inch.step");
  WriteStep(BRepPrimAPI_MakeBox(25.4, 50.8, 76.2).Shape(), inch, "INCH");
  const CadAssembly a = LoadCad(inch, Fresh());
  EXPECT_NEAR(a.unit_m, 0.0254, 1e-12) << a.unit;
  const Eigen::Vector3f size = a.Flatten().Bounds().sizes();
  EXPECT_NEAR(size.x(), 0.0254f, 1e-6f);
  EXPECT_NEAR(size.y(), 0.0508f, 1e-6f);
  EXPECT_NEAR(size.z(), 0.0762f, 1e-6f);
  // The same file with its numbers (1, 2, 3) taken as centimetres, as for a wrong unit.
  CadOptions cm = Fresh();
  cm.unit_m = 0.01;
  const Eigen::Vector3f as_cm = LoadCad(inch, cm).Flatten().Bounds().sizes();
  EXPECT_NEAR(as_cm.x(), 0.01f, 1e-6f);
  EXPECT_NEAR(as_cm.z(), 0.03f, 1e-6f);
  EXPECT_EQ(CadUnitMetres("inch"), 0.0254);
  EXPECT_EQ(CadUnitName(0.01), "cm");
}

TEST(Cad, BrokenAndOddFilesGiveAClearErrorNamingTheFile) {
  // Zero bytes.
  const std::string empty = Out("empty.step");
  std::ofstream(empty).close();
  EXPECT_NE(ErrorOf(empty).find("empty"), std::string::npos) << ErrorOf(empty);
  // Not STEP at all.
  const std::string html = Out("page.step");
  std::ofstream(html) << "<html><body>404 Not Found</body></html>\n";
  EXPECT_NE(ErrorOf(html).find("not a STEP file"), std::string::npos) << ErrorOf(html);
  // Truncated: the first 40 % of a real file.
  const std::string real = kOcctData + "/step/linkrods.step";
  if (std::filesystem::exists(real)) {
    const std::string bytes = ReadFile(real);
    const std::string cut = Out("linkrods_truncated.step");
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() * 2 / 5);
    const std::string e = ErrorOf(cut);
    std::cout << "[ message  ] truncated: " << e << "\n";
    EXPECT_FALSE(e.empty()) << "a truncated file read as if whole";
  }
  // An assembly with no part in it.
  {
    Handle(TDocStd_Document) doc;
    XCAFApp_Application::GetApplication()->NewDocument("MDTV-XCAF", doc);
    Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
    const TDF_Label top = st->NewShape();
    TDataStd_Name::Set(top, "nothing_yet");
    const std::string path = Out("empty_assembly.step");
    STEPCAFControl_Writer writer;
    writer.Transfer(doc, STEPControl_AsIs);
    writer.Write(path.c_str());
    const std::string e = ErrorOf(path);
    std::cout << "[ message  ] empty assembly: " << e << "\n";
    EXPECT_FALSE(e.empty());
  }
  // A part with no solid: one edge.
  {
    const std::string path = Out("edge_only.step");
    WriteStep(BRepBuilderAPI_MakeEdge(gp_Pnt(0, 0, 0), gp_Pnt(10, 0, 0)).Edge(), path);
    const std::string e = ErrorOf(path);
    std::cout << "[ message  ] an edge only: " << e << "\n";
    EXPECT_NE(e.find("no surface"), std::string::npos) << e;
  }
  // A part with no solid but a surface: one square face, 40 x 30 mm. A correct, open mesh.
  {
    const std::string path = Out("face_only.step");
    WriteStep(BRepBuilderAPI_MakeFace(gp_Pln(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 0, 40, 0, 30).Face(), path);
    const CadAssembly a = LoadCad(path, Fresh());
    ASSERT_EQ(a.shapes.size(), 1u);
    EXPECT_EQ(a.shapes[0].solids, 0);
    EXPECT_FALSE(a.shapes[0].closed);
    const Eigen::Vector3f size = a.Flatten().Bounds().sizes();
    EXPECT_NEAR(size.x(), 0.040f, 1e-6f);
    EXPECT_NEAR(size.y(), 0.030f, 1e-6f);
    EXPECT_EQ(size.z(), 0.0f);
  }
  // A real IGES file far too big for its unit (a hammer 38 m long), and the same bounded in time.
  const std::string hammer = kOcctData + "/iges/hammer.iges";
  if (std::filesystem::exists(hammer)) {
    const std::string e = ErrorOf(hammer, Fresh(5.0));
    std::cout << "[ message  ] hammer: " << e << "\n";
    EXPECT_NE(e.find("wrong unit"), std::string::npos) << e;
    CadOptions slow = Fresh(0.01);
    slow.timeout_s = 1.0;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string late = ErrorOf(hammer, slow);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_NE(late.find("longer than"), std::string::npos) << late;
    EXPECT_LT(s, 3.0);
  }
  // Missing, and not a CAD file.
  EXPECT_NE(ErrorOf(Out("missing.step")).find("not found"), std::string::npos);
}

TEST(Cad, ResultsAreCachedByContentAndSettings) {
  const std::string path = Out("cached_sphere.step");
  WriteStep(BRepPrimAPI_MakeSphere(10).Shape(), path);
  CadOptions o;
  o.cache_dir = Out("cache");
  std::filesystem::remove_all(o.cache_dir);
  const CadAssembly first = LoadCad(path, o);
  EXPECT_FALSE(first.from_cache);
  const CadAssembly second = LoadCad(path, o);
  EXPECT_TRUE(second.from_cache);
  EXPECT_EQ(second.TriangleCount(), first.TriangleCount());
  EXPECT_EQ(second.Flatten().Bounds().sizes(), first.Flatten().Bounds().sizes());
  // Another deviation is another result.
  o.deviation_mm = 0.5;
  const CadAssembly coarse = LoadCad(path, o);
  EXPECT_FALSE(coarse.from_cache);
  EXPECT_LT(coarse.TriangleCount(), first.TriangleCount());
  // A damaged cache file is read again from the CAD file, and replaced.
  for (const auto& f : std::filesystem::directory_iterator(o.cache_dir))
    std::ofstream(f.path(), std::ios::binary | std::ios::trunc) << "SARCAD\n garbage";
  const CadAssembly again = LoadCad(path, o);
  EXPECT_FALSE(again.from_cache);
  EXPECT_EQ(again.TriangleCount(), coarse.TriangleCount());
  EXPECT_TRUE(LoadCad(path, o).from_cache);
}

}  // namespace
}  // namespace sar
