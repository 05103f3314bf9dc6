// STEP and IGES through Open CASCADE's XDE readers (STEPCAFControl_Reader, IGESCAFControl_Reader),
// tessellated by BRepMesh_IncrementalMesh. Open CASCADE runs in a forked child: it is handed the
// file, sends back the tessellated tree through a pipe in the cache's format, and is killed when
// it takes longer than CadOptions::timeout_s. A crash or a hang in the reader is then an
// InputError for the caller, not its end. The child touches nothing of the parent's but the pipe.
#include "sar/assets/cad.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <BRepMesh_IncrementalMesh.hxx>
#include <BRepTools.hxx>
#include <BRep_Tool.hxx>
#include <GeomLProp_SLProps.hxx>
#include <Geom_Surface.hxx>
#include <IGESCAFControl_Reader.hxx>
#include <IGESControl_Reader.hxx>
#include <IGESData_IGESModel.hxx>
#include <IMeshTools_Parameters.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_Printer.hxx>
#include <Poly.hxx>
#include <Poly_Triangulation.hxx>
#include <Quantity_ColorRGBA.hxx>
#include <STEPCAFControl_Reader.hxx>
#include <STEPControl_Reader.hxx>
#include <Standard_Failure.hxx>
#include <TColStd_SequenceOfAsciiString.hxx>
#include <TDF_Label.hxx>
#include <TDF_LabelSequence.hxx>
#include <TDF_Tool.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <TopExp_Explorer.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Face.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_ColorTool.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <unordered_map>

#include "sar/core/error.h"
#include "sar/core/hash.h"
#include "sar/core/paths.h"

namespace sar {
namespace {

// Bump when the importer's output changes: cached results of older versions are not read.
constexpr uint32_t kCacheVersion = 2;
constexpr char kMagic[8] = {'S', 'A', 'R', 'C', 'A', 'D', '\n', '\0'};
constexpr size_t kMaxTriangles = 20'000'000;
// A tessellation is refined until its measured deviation is within this share of the one asked
// for (the measure samples four points a triangle, not all of it), at most kRefinements times.
constexpr double kDeviationMargin = 0.8;
constexpr int kRefinements = 4;

double Seconds() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// ---------------------------------------------------------------------------------------------
// The result as bytes (the cache file and the pipe from the child), read back with bounds checks.

class Writer {
 public:
  template <typename T>
  void Put(const T& v) {
    out_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void Put(const std::string& s) {
    Put(static_cast<uint64_t>(s.size()));
    out_ += s;
  }
  template <typename T>
  void PutVector(const std::vector<T>& v) {
    Put(static_cast<uint64_t>(v.size()));
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  std::string& bytes() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
  template <typename T>
  T Get() {
    T v;
    Need(sizeof v);
    std::memcpy(static_cast<void*>(&v), in_.data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  std::string GetString() {
    const auto n = Get<uint64_t>();
    Need(n);
    std::string s(in_.substr(at_, n));
    at_ += n;
    return s;
  }
  template <typename T>
  std::vector<T> GetVector() {
    const auto n = Get<uint64_t>();
    if (n > (in_.size() - at_) / sizeof(T)) throw std::runtime_error("truncated");
    std::vector<T> v(n);
    std::memcpy(static_cast<void*>(v.data()), in_.data() + at_, n * sizeof(T));
    at_ += n * sizeof(T);
    return v;
  }
  bool AtEnd() const { return at_ == in_.size(); }

 private:
  void Need(size_t n) const {
    if (n > in_.size() - at_) throw std::runtime_error("truncated");
  }
  std::string_view in_;
  size_t at_ = 0;
};

void PutIsometry(Writer& w, const Eigen::Isometry3d& x) {
  for (int i = 0; i < 16; ++i) w.Put(x.matrix().data()[i]);
}
Eigen::Isometry3d GetIsometry(Reader& r) {
  Eigen::Isometry3d x;
  for (int i = 0; i < 16; ++i) x.matrix().data()[i] = r.Get<double>();
  return x;
}

std::string Serialize(const CadAssembly& a) {
  Writer w;
  w.bytes().append(kMagic, sizeof kMagic);
  w.Put(kCacheVersion);
  w.Put(a.format);
  w.Put(a.unit);
  w.Put(a.unit_m);
  w.Put(a.read_s);
  w.Put(a.mesh_s);
  w.Put(static_cast<uint64_t>(a.warnings.size()));
  for (const auto& s : a.warnings) w.Put(s);
  w.Put(static_cast<uint64_t>(a.nodes.size()));
  for (const CadNode& n : a.nodes) {
    w.Put(n.name);
    w.Put(n.product);
    w.Put(static_cast<int32_t>(n.parent));
    std::vector<int32_t> children(n.children.begin(), n.children.end());
    w.PutVector(children);
    PutIsometry(w, n.parent_from_node);
    PutIsometry(w, n.assembly_from_node);
    w.Put(static_cast<int32_t>(n.shape));
    w.Put(static_cast<uint8_t>(n.has_color));
    w.Put(n.color);
  }
  w.Put(static_cast<uint64_t>(a.shapes.size()));
  for (const CadShape& s : a.shapes) {
    w.Put(s.product);
    w.Put(static_cast<int32_t>(s.solids));
    w.Put(static_cast<int32_t>(s.faces));
    w.Put(static_cast<uint8_t>(s.closed));
    w.Put(s.deviation_mm);
    w.Put(static_cast<uint64_t>(s.mesh.materials.size()));
    for (const MeshMaterial& m : s.mesh.materials) {
      w.Put(m.name);
      w.Put(m.base_color);
    }
    w.Put(static_cast<uint64_t>(s.mesh.primitives.size()));
    for (const MeshPrimitive& p : s.mesh.primitives) {
      w.PutVector(p.positions);
      w.PutVector(p.normals);
      w.PutVector(p.indices);
      w.Put(static_cast<int32_t>(p.material));
    }
  }
  return std::move(w.bytes());
}

CadAssembly Deserialize(std::string_view bytes, const std::string& source) {
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    throw std::runtime_error("not a CAD cache file");
  Reader r(bytes.substr(sizeof kMagic));
  if (r.Get<uint32_t>() != kCacheVersion) throw std::runtime_error("another version");
  CadAssembly a;
  a.source = source;
  a.format = r.GetString();
  a.unit = r.GetString();
  a.unit_m = r.Get<double>();
  a.read_s = r.Get<double>();
  a.mesh_s = r.Get<double>();
  for (auto n = r.Get<uint64_t>(); n > 0; --n) a.warnings.push_back(r.GetString());
  const auto node_count = r.Get<uint64_t>();
  for (uint64_t i = 0; i < node_count; ++i) {
    CadNode n;
    n.name = r.GetString();
    n.product = r.GetString();
    n.parent = r.Get<int32_t>();
    for (int32_t c : r.GetVector<int32_t>()) n.children.push_back(c);
    n.parent_from_node = GetIsometry(r);
    n.assembly_from_node = GetIsometry(r);
    n.shape = r.Get<int32_t>();
    n.has_color = r.Get<uint8_t>() != 0;
    n.color = r.Get<Eigen::Vector4f>();
    a.nodes.push_back(std::move(n));
  }
  const auto shape_count = r.Get<uint64_t>();
  for (uint64_t i = 0; i < shape_count; ++i) {
    CadShape s;
    s.product = r.GetString();
    s.solids = r.Get<int32_t>();
    s.faces = r.Get<int32_t>();
    s.closed = r.Get<uint8_t>() != 0;
    s.deviation_mm = r.Get<double>();
    for (auto n = r.Get<uint64_t>(); n > 0; --n) {
      MeshMaterial m;
      m.name = r.GetString();
      m.base_color = r.Get<Eigen::Vector4f>();
      s.mesh.materials.push_back(m);
    }
    for (auto n = r.Get<uint64_t>(); n > 0; --n) {
      MeshPrimitive p;
      p.positions = r.GetVector<Eigen::Vector3f>();
      p.normals = r.GetVector<Eigen::Vector3f>();
      p.indices = r.GetVector<uint32_t>();
      p.material = r.Get<int32_t>();
      for (uint32_t k : p.indices)
        if (k >= p.positions.size()) throw std::runtime_error("index out of range");
      if (p.normals.size() != p.positions.size()) throw std::runtime_error("normals");
      s.mesh.primitives.push_back(std::move(p));
    }
    s.mesh.source = source;
    a.shapes.push_back(std::move(s));
  }
  if (!r.AtEnd()) throw std::runtime_error("trailing bytes");
  for (const CadNode& n : a.nodes)
    if (n.shape >= static_cast<int>(a.shapes.size()) || n.parent >= static_cast<int>(a.nodes.size()))
      throw std::runtime_error("index out of range");
  return a;
}

// ---------------------------------------------------------------------------------------------
// Open CASCADE's side (the child process only).

// Collects Open CASCADE's failure and alarm messages instead of printing them to stdout.
class MessageCollector : public Message_Printer {
 public:
  std::vector<std::string>& lines() const { return lines_; }

 protected:
  void send(const TCollection_AsciiString& text, const Message_Gravity gravity) const override {
    if (gravity < Message_Alarm || lines_.size() >= 50) return;
    std::string s = text.ToCString();
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
    if (!s.empty()) lines_.push_back(s);
  }

 private:
  mutable std::vector<std::string> lines_;
};

std::string Utf8(const TCollection_ExtendedString& s) {
  std::string out(static_cast<size_t>(s.LengthOfCString()) + 1, '\0');
  char* p = out.data();
  const int n = s.ToUTF8CString(p);
  out.resize(static_cast<size_t>(std::max(0, n)));
  return out;
}

std::string LabelName(const TDF_Label& label) {
  Handle(TDataStd_Name) name;
  return label.FindAttribute(TDataStd_Name::GetID(), name) ? Utf8(name->Get()) : std::string();
}

Eigen::Isometry3d ToIsometry(const gp_Trsf& t, double metres_per_unit, std::vector<std::string>* warnings) {
  if (std::abs(t.ScaleFactor() - 1.0) > 1e-9)
    warnings->push_back("a placement scales its part by " + std::to_string(t.ScaleFactor()) + "; the scale is kept");
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) x.linear()(r, c) = t.Value(r + 1, c + 1) / t.ScaleFactor();
    x.translation()(r) = t.Value(r + 1, 4) * metres_per_unit;
  }
  return x;
}

// Metres per unit for the names STEP and IGES files give their length units.
double UnitFromFileName(std::string name) {
  name = Lower(name);
  static const std::map<std::string, double> kUnits = {{"mm", 0.001},
                                                       {"millimetre", 0.001},
                                                       {"millimeter", 0.001},
                                                       {"cm", 0.01},
                                                       {"centimetre", 0.01},
                                                       {"centimeter", 0.01},
                                                       {"m", 1.0},
                                                       {"metre", 1.0},
                                                       {"meter", 1.0},
                                                       {"in", 0.0254},
                                                       {"inch", 0.0254},
                                                       {"ft", 0.3048},
                                                       {"foot", 0.3048},
                                                       {"feet", 0.3048},
                                                       {"um", 1e-6},
                                                       {"micron", 1e-6},
                                                       {"micrometre", 1e-6},
                                                       {"km", 1000.0},
                                                       {"mil", 2.54e-5},
                                                       {"dm", 0.1}};
  const auto it = kUnits.find(name);
  return it == kUnits.end() ? 0.0 : it->second;
}

// Welds positions closer than `tolerance` and says whether every edge has two triangles.
bool IsClosed(const Mesh& mesh, float tolerance) {
  std::vector<Eigen::Vector3f> points;
  std::vector<uint32_t> tris;
  for (const MeshPrimitive& p : mesh.primitives) {
    const auto base = static_cast<uint32_t>(points.size());
    points.insert(points.end(), p.positions.begin(), p.positions.end());
    for (uint32_t i : p.indices) tris.push_back(base + i);
  }
  if (tris.empty()) return false;
  // Grid cells of the tolerance; a point joins an earlier one within tolerance in its 27 cells.
  const float cell = tolerance;
  auto key = [&](int x, int y, int z) {
    return (static_cast<uint64_t>(x & 0x1fffff) << 42) | (static_cast<uint64_t>(y & 0x1fffff) << 21) |
           static_cast<uint64_t>(z & 0x1fffff);
  };
  std::unordered_map<uint64_t, std::vector<uint32_t>> grid;
  std::vector<uint32_t> weld(points.size());
  for (uint32_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& q = points[i];
    const int cx = static_cast<int>(std::floor(q.x() / cell)), cy = static_cast<int>(std::floor(q.y() / cell)),
              cz = static_cast<int>(std::floor(q.z() / cell));
    uint32_t found = i;
    for (int dx = -1; dx <= 1 && found == i; ++dx)
      for (int dy = -1; dy <= 1 && found == i; ++dy)
        for (int dz = -1; dz <= 1 && found == i; ++dz) {
          const auto it = grid.find(key(cx + dx, cy + dy, cz + dz));
          if (it == grid.end()) continue;
          for (uint32_t j : it->second)
            if ((points[j] - q).squaredNorm() <= tolerance * tolerance) {
              found = j;
              break;
            }
        }
    weld[i] = found;
    if (found == i) grid[key(cx, cy, cz)].push_back(i);
  }
  std::unordered_map<uint64_t, int> edges;
  for (size_t t = 0; t + 2 < tris.size(); t += 3) {
    const uint32_t v[3] = {weld[tris[t]], weld[tris[t + 1]], weld[tris[t + 2]]};
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;  // collapsed at a pole or apex
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = std::min(v[e], v[(e + 1) % 3]), b = std::max(v[e], v[(e + 1) % 3]);
      ++edges[(static_cast<uint64_t>(a) << 32) | b];
    }
  }
  return std::all_of(edges.begin(), edges.end(), [](const auto& e) { return e.second == 2; });
}

class Importer {
 public:
  Importer(const std::string& path, const CadOptions& options) : path_(path), options_(options) {}

  CadAssembly Run() {
    Handle(Message_Messenger) messenger = Message::DefaultMessenger();
    messenger->ChangePrinters().Clear();
    Handle(MessageCollector) collector = new MessageCollector;
    messenger->AddPrinter(collector);
    collector_ = collector.get();

    const double t0 = Seconds();
    Handle(TDocStd_Document) doc;
    XCAFApp_Application::GetApplication()->NewDocument("MDTV-XCAF", doc);
    const std::string ext = Lower(std::filesystem::path(path_).extension().string());
    out_.format = ext == ".iges" || ext == ".igs" ? "IGES" : "STEP";
    double file_unit_m = 0;
    if (out_.format == "STEP") {
      STEPCAFControl_Reader reader;
      reader.SetColorMode(true);
      reader.SetNameMode(true);
      reader.SetLayerMode(false);
      reader.SetPropsMode(false);
      if (reader.ReadFile(path_.c_str()) != IFSelect_RetDone) Fail("not a STEP file Open CASCADE can read");
      TColStd_SequenceOfAsciiString lengths, angles, solid_angles;
      reader.ChangeReader().FileUnits(lengths, angles, solid_angles);
      if (!lengths.IsEmpty()) out_.unit = lengths.First().ToCString();
      if (reader.ChangeReader().NbRootsForTransfer() == 0) Fail("the file holds no product with a shape");
      if (!reader.Transfer(doc)) Fail("Open CASCADE could not turn the file's products into shapes");
    } else {
      IGESCAFControl_Reader reader;
      reader.SetColorMode(true);
      reader.SetNameMode(true);
      reader.SetLayerMode(false);
      if (reader.ReadFile(path_.c_str()) != IFSelect_RetDone) Fail("not an IGES file Open CASCADE can read");
      const Handle(IGESData_IGESModel) model = reader.IGESModel();
      if (!model.IsNull() && !model->GlobalSection().UnitName().IsNull())
        out_.unit = model->GlobalSection().UnitName()->ToCString();
      if (reader.NbRootsForTransfer() == 0) Fail("the file holds no entity with a shape");
      if (!reader.Transfer(doc)) Fail("Open CASCADE could not turn the file's entities into shapes");
    }
    file_unit_m = UnitFromFileName(out_.unit);
    double doc_unit_m = 0.001;
    XCAFDoc_DocumentTool::GetLengthUnit(doc, doc_unit_m);
    // The document holds the file's numbers converted to its own unit (doc_unit_m). A wrong unit
    // in the file is mended by the ratio of the true unit to the one the file says.
    double scale = 1.0;
    if (options_.unit_m > 0) {
      if (file_unit_m <= 0)
        Fail("the file's length unit '" + out_.unit + "' is not one this reader knows, so it cannot be overridden");
      scale = options_.unit_m / file_unit_m;
    }
    metres_per_unit_ = doc_unit_m * scale;
    out_.unit_m = options_.unit_m > 0 ? options_.unit_m : file_unit_m;
    out_.read_s = Seconds() - t0;

    shapes_ = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
    colors_ = XCAFDoc_DocumentTool::ColorTool(doc->Main());
    TDF_LabelSequence roots;
    shapes_->GetFreeShapes(roots);
    const double t1 = Seconds();
    for (int i = 1; i <= roots.Length(); ++i) AddNode(roots.Value(i), -1, 0);
    out_.mesh_s = Seconds() - t1;
    if (out_.nodes.empty()) Fail("the file holds no shape");
    return std::move(out_);
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    std::string message = what;
    const auto& lines = collector_->lines();
    for (size_t i = 0; i < lines.size() && i < 3; ++i) message += (i == 0 ? " (Open CASCADE: " : "; ") + lines[i];
    if (!lines.empty()) message += ")";
    throw std::runtime_error(message);
  }

  bool ColorOf(const TDF_Label& label, Eigen::Vector4f* color) const {
    Quantity_ColorRGBA c;
    if (!colors_->GetColor(label, XCAFDoc_ColorSurf, c) && !colors_->GetColor(label, XCAFDoc_ColorGen, c)) return false;
    // Open CASCADE keeps colours linear; glTF's base colour factors are linear too.
    *color = Eigen::Vector4f(static_cast<float>(c.GetRGB().Red()),
                             static_cast<float>(c.GetRGB().Green()),
                             static_cast<float>(c.GetRGB().Blue()),
                             c.Alpha());
    return true;
  }

  void AddNode(const TDF_Label& label, int parent, int depth) {
    if (depth > 64) Fail("the assembly tree is more than 64 levels deep (a cycle?)");
    TDF_Label prototype = label;
    TopLoc_Location instance;
    if (XCAFDoc_ShapeTool::IsReference(label)) {
      XCAFDoc_ShapeTool::GetReferredShape(label, prototype);
      instance = XCAFDoc_ShapeTool::GetLocation(label);
    }
    const TopoDS_Shape shape = XCAFDoc_ShapeTool::GetShape(prototype);
    CadNode node;
    node.product = LabelName(prototype);
    node.name = LabelName(label);
    if (node.name.empty()) node.name = node.product;
    node.parent = parent;
    node.parent_from_node =
        ToIsometry((instance * shape.Location()).Transformation(), metres_per_unit_, &out_.warnings);
    node.assembly_from_node = parent < 0
                                  ? node.parent_from_node
                                  : out_.nodes[static_cast<size_t>(parent)].assembly_from_node * node.parent_from_node;
    Eigen::Vector4f color;
    if (ColorOf(label, &color) || ColorOf(prototype, &color)) {
      node.has_color = true;
      node.color = color;
    } else if (parent >= 0 && out_.nodes[static_cast<size_t>(parent)].has_color) {
      node.has_color = true;
      node.color = out_.nodes[static_cast<size_t>(parent)].color;
    }
    const int index = static_cast<int>(out_.nodes.size());
    if (parent >= 0) out_.nodes[static_cast<size_t>(parent)].children.push_back(index);
    out_.nodes.push_back(node);
    if (XCAFDoc_ShapeTool::IsAssembly(prototype)) {
      TDF_LabelSequence components;
      XCAFDoc_ShapeTool::GetComponents(prototype, components);
      for (int i = 1; i <= components.Length(); ++i) AddNode(components.Value(i), index, depth + 1);
      return;
    }
    TCollection_AsciiString entry;
    TDF_Tool::Entry(prototype, entry);
    const auto known = shape_of_label_.find(entry.ToCString());
    if (known != shape_of_label_.end()) {
      out_.nodes[static_cast<size_t>(index)].shape = known->second;
      return;
    }
    const int s = Tessellate(shape.Located(TopLoc_Location()), node);
    shape_of_label_[entry.ToCString()] = s;
    out_.nodes[static_cast<size_t>(index)].shape = s;
  }

  // The largest distance, in the document's unit, between a triangle's middle or an edge's
  // midpoint and the surface at the same (u, v), where a chord's sag is largest.
  static double WorstDeviation(const TopoDS_Shape& shape) {
    double worst = 0;
    for (TopExp_Explorer e(shape, TopAbs_FACE); e.More(); e.Next()) {
      const TopoDS_Face& face = TopoDS::Face(e.Current());
      TopLoc_Location where;
      const Handle(Poly_Triangulation) tri = BRep_Tool::Triangulation(face, where);
      const Handle(Geom_Surface) surface = BRep_Tool::Surface(face);
      if (tri.IsNull() || surface.IsNull() || !tri->HasUVNodes()) continue;
      const gp_Trsf trsf = where.Transformation();
      for (int i = 1; i <= tri->NbTriangles(); ++i) {
        int v[3];
        tri->Triangle(i).Get(v[0], v[1], v[2]);
        gp_XYZ p[3];
        gp_XY uv[3];
        for (int k = 0; k < 3; ++k) {
          p[k] = tri->Node(v[k]).Transformed(trsf).XYZ();
          uv[k] = tri->UVNode(v[k]).XY();
        }
        // The part of the offset along the surface's normal there: (u, v) interpolated linearly
        // lands a little beside the chord's foot on the surface (far beside it at a sphere's
        // pole, where u is any), and that sideways part is no distance to the surface.
        const auto sag = [&](const gp_XY& at, const gp_XYZ& chord) {
          gp_Pnt on;
          gp_Vec du, dv;
          surface->D1(at.X(), at.Y(), on, du, dv);
          const gp_XYZ offset = chord - on.XYZ();
          const gp_XYZ n = du.XYZ().Crossed(dv.XYZ());
          const double length = n.Modulus();
          worst = std::max(worst, length > 1e-12 ? std::abs(offset.Dot(n)) / length : offset.Modulus());
        };
        sag((uv[0] + uv[1] + uv[2]) / 3, (p[0] + p[1] + p[2]) / 3);
        for (int k = 0; k < 3; ++k) sag((uv[k] + uv[(k + 1) % 3]) / 2, (p[k] + p[(k + 1) % 3]) / 2);
      }
    }
    return worst;
  }

  int Tessellate(const TopoDS_Shape& shape, const CadNode& node) {
    CadShape out;
    out.product = node.product;
    for (TopExp_Explorer e(shape, TopAbs_SOLID); e.More(); e.Next()) ++out.solids;
    IMeshTools_Parameters params;
    // Deviation and angle in the document's unit; the lesson's millimetres are the true ones.
    params.Deflection = options_.deviation_mm * 0.001 / metres_per_unit_;
    params.Angle = options_.angle_deg * M_PI / 180.0;
    params.Relative = false;
    params.InParallel = true;
    // BRepMesh keeps its deflection at the points it checks, not everywhere: on a sphere it
    // leaves twice the deviation between them. Each triangle's middle and edge midpoints are
    // measured against the true surface, and the shape meshed again, finer, until they hold.
    const double wanted = params.Deflection;
    for (int attempt = 0;; ++attempt) {
      BRepMesh_IncrementalMesh mesher(shape, params);
      const double worst = WorstDeviation(shape);
      if (worst <= wanted * kDeviationMargin || attempt == kRefinements) {
        out.deviation_mm = worst * metres_per_unit_ * 1000;
        break;
      }
      BRepTools::Clean(shape);
      params.Deflection *= std::max(0.25, wanted * kDeviationMargin / worst * 0.9);
    }
    std::map<std::array<float, 4>, int> primitive_of_color;
    int untriangulated = 0;
    const float m = static_cast<float>(metres_per_unit_);
    for (TopExp_Explorer e(shape, TopAbs_FACE); e.More(); e.Next()) {
      ++out.faces;
      const TopoDS_Face& face = TopoDS::Face(e.Current());
      TopLoc_Location where;
      const Handle(Poly_Triangulation) tri = BRep_Tool::Triangulation(face, where);
      if (tri.IsNull() || tri->NbTriangles() == 0) {
        ++untriangulated;
        continue;
      }
      Eigen::Vector4f color = node.color;
      Quantity_ColorRGBA c;
      if (colors_->GetColor(face, XCAFDoc_ColorSurf, c) || colors_->GetColor(face, XCAFDoc_ColorGen, c))
        color = Eigen::Vector4f(static_cast<float>(c.GetRGB().Red()),
                                static_cast<float>(c.GetRGB().Green()),
                                static_cast<float>(c.GetRGB().Blue()),
                                c.Alpha());
      const std::array<float, 4> key = {color[0], color[1], color[2], color[3]};
      auto [it, added] = primitive_of_color.try_emplace(key, static_cast<int>(out.mesh.primitives.size()));
      if (added) {
        MeshMaterial material;
        material.name = node.product + (primitive_of_color.size() > 1 ? "_" + std::to_string(it->second) : "");
        material.base_color = color;
        out.mesh.materials.push_back(material);
        MeshPrimitive p;
        p.material = it->second;
        out.mesh.primitives.push_back(p);
      }
      MeshPrimitive& p = out.mesh.primitives[static_cast<size_t>(it->second)];
      const gp_Trsf trsf = where.Transformation();
      const bool reversed = face.Orientation() == TopAbs_REVERSED;
      // Normals of the true surface where it has one at the node, else of the triangles. The
      // surface comes placed where the face is (the triangulation's nodes need `trsf`).
      const Handle(Geom_Surface) surface = BRep_Tool::Surface(face);
      const bool uv = tri->HasUVNodes() && !surface.IsNull();
      if (!uv && !tri->HasNormals()) Poly::ComputeNormals(tri);
      const auto base = static_cast<uint32_t>(p.positions.size());
      for (int i = 1; i <= tri->NbNodes(); ++i) {
        const gp_Pnt q = tri->Node(i).Transformed(trsf);
        p.positions.emplace_back(
            static_cast<float>(q.X()) * m, static_cast<float>(q.Y()) * m, static_cast<float>(q.Z()) * m);
        gp_Dir n(0, 0, 1);
        bool have = false;
        if (uv) {
          const gp_Pnt2d at = tri->UVNode(i);
          GeomLProp_SLProps props(surface, at.X(), at.Y(), 1, 1e-9);
          if (props.IsNormalDefined()) {
            n = props.Normal();
            have = true;
          }
        } else if (tri->HasNormals()) {
          n = tri->Normal(i).Transformed(trsf);
          have = true;
        }
        if (have) {
          if (reversed) n.Reverse();
          p.normals.emplace_back(static_cast<float>(n.X()), static_cast<float>(n.Y()), static_cast<float>(n.Z()));
        } else {
          p.normals.emplace_back(Eigen::Vector3f::Zero());  // from the triangles, below
        }
      }
      for (int i = 1; i <= tri->NbTriangles(); ++i) {
        int a, b, c3;
        tri->Triangle(i).Get(a, b, c3);
        if (reversed) std::swap(b, c3);
        p.indices.push_back(base + static_cast<uint32_t>(a - 1));
        p.indices.push_back(base + static_cast<uint32_t>(b - 1));
        p.indices.push_back(base + static_cast<uint32_t>(c3 - 1));
      }
      triangles_ += static_cast<size_t>(tri->NbTriangles());
      if (triangles_ > kMaxTriangles)
        Fail("the tessellation passes " + std::to_string(kMaxTriangles) + " triangles: give a larger deviation");
    }
    // Nodes without a surface normal (a sphere's pole, a cone's apex): the triangles' average.
    for (MeshPrimitive& p : out.mesh.primitives) {
      std::vector<Eigen::Vector3f> sum(p.positions.size(), Eigen::Vector3f::Zero());
      for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
        const Eigen::Vector3f n = (p.positions[p.indices[t + 1]] - p.positions[p.indices[t]])
                                      .cross(p.positions[p.indices[t + 2]] - p.positions[p.indices[t]]);
        for (int k = 0; k < 3; ++k) sum[p.indices[t + static_cast<size_t>(k)]] += n;
      }
      for (size_t i = 0; i < p.normals.size(); ++i) {
        if (p.normals[i].squaredNorm() > 0.5f) continue;
        p.normals[i] = sum[i].squaredNorm() > 0 ? sum[i].normalized() : Eigen::Vector3f::UnitZ();
      }
    }
    if (untriangulated > 0)
      out_.warnings.push_back(node.product + ": " + std::to_string(untriangulated) + " of " +
                              std::to_string(out.faces) + " faces could not be tessellated (left out)");
    // Welded within a thousandth of the deviation: the nodes two faces share on an edge.
    out.closed = out.solids > 0 && IsClosed(out.mesh, static_cast<float>(options_.deviation_mm * 1e-6));
    if (out.solids > 0 && !out.closed)
      out_.warnings.push_back(node.product + ": a solid whose mesh is not closed (a face missing or an open shell)");
    out_.shapes.push_back(std::move(out));
    return static_cast<int>(out_.shapes.size()) - 1;
  }

  std::string path_;
  CadOptions options_;
  CadAssembly out_;
  double metres_per_unit_ = 0.001;
  size_t triangles_ = 0;
  Handle(XCAFDoc_ShapeTool) shapes_;
  Handle(XCAFDoc_ColorTool) colors_;
  std::map<std::string, int> shape_of_label_;
  const MessageCollector* collector_ = nullptr;
};

// ---------------------------------------------------------------------------------------------
// The child process.

bool WriteAll(int fd, const char* data, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    data += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

[[noreturn]] void ChildMain(int fd, const std::string& path, const CadOptions& options) {
  // Open CASCADE prints to stdout and stderr in places; the parent's console is not its to use.
  const int null = ::open("/dev/null", O_WRONLY);
  if (null >= 0) {
    ::dup2(null, 1);
    ::dup2(null, 2);
  }
  std::string reply;
  try {
    reply = "O" + Serialize(Importer(path, options).Run());
  } catch (const Standard_Failure& e) {
    reply = std::string("EOpen CASCADE failed: ") + e.GetMessageString();
  } catch (const std::exception& e) {
    reply = std::string("E") + e.what();
  } catch (...) {
    reply = "Ean unknown exception in Open CASCADE";
  }
  _exit(WriteAll(fd, reply.data(), reply.size()) ? 0 : 3);
}

// Runs the import in a child and returns its reply ('O' + result or 'E' + message).
std::string RunBounded(const std::string& path, const CadOptions& options) {
  int fds[2];
  if (::pipe(fds) != 0)
    throw InputError({path, 0, 0, ""}, std::string("cannot start the CAD reader: ") + std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw InputError({path, 0, 0, ""}, std::string("cannot start the CAD reader: ") + std::strerror(errno));
  }
  if (pid == 0) {
    ::close(fds[0]);
    ChildMain(fds[1], path, options);
  }
  ::close(fds[1]);
  std::string reply;
  const double deadline = Seconds() + options.timeout_s;
  bool timed_out = false;
  char buffer[1 << 16];
  for (;;) {
    const double left = deadline - Seconds();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(std::min(left, 1.0) * 1000) + 1);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;
    const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    reply.append(buffer, static_cast<size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) {
    char s[160];
    std::snprintf(s,
                  sizeof s,
                  "reading and tessellating took longer than %.0f s and was stopped (a larger deviation, "
                  "or a longer timeout, may help)",
                  options.timeout_s);
    throw InputError({path, 0, 0, ""}, s);
  }
  if (WIFSIGNALED(status))
    throw InputError(
        {path, 0, 0, ""},
        "Open CASCADE crashed on this file (signal " + std::to_string(WTERMSIG(status)) + "): it is likely damaged");
  if (reply.empty() || (reply[0] != 'O' && reply[0] != 'E'))
    throw InputError({path, 0, 0, ""},
                     "the CAD reader ended without an answer (exit status " +
                         std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
  return reply;
}

}  // namespace

std::vector<int> CadAssembly::Leaves() const {
  std::vector<int> out;
  std::vector<int> stack;
  for (int i = static_cast<int>(nodes.size()) - 1; i >= 0; --i)
    if (nodes[static_cast<size_t>(i)].parent < 0) stack.push_back(i);
  while (!stack.empty()) {
    const int n = stack.back();
    stack.pop_back();
    const CadNode& node = nodes[static_cast<size_t>(n)];
    if (node.shape >= 0) out.push_back(n);
    for (auto it = node.children.rbegin(); it != node.children.rend(); ++it) stack.push_back(*it);
  }
  return out;
}

std::string CadAssembly::Path(int node) const {
  std::string path;
  for (int n = node; n >= 0; n = nodes[static_cast<size_t>(n)].parent)
    path = nodes[static_cast<size_t>(n)].name + (path.empty() ? "" : "/" + path);
  return path;
}

size_t CadAssembly::TriangleCount() const {
  size_t n = 0;
  for (int leaf : Leaves())
    n += shapes[static_cast<size_t>(nodes[static_cast<size_t>(leaf)].shape)].mesh.TriangleCount();
  return n;
}

Mesh CadAssembly::PartMesh(int node) const {
  const CadNode& n = nodes.at(static_cast<size_t>(node));
  SAR_CHECK(n.shape >= 0);
  Mesh mesh = shapes[static_cast<size_t>(n.shape)].mesh;
  mesh.source = source;
  // A colour given to the instance (not to its part or faces) paints it.
  if (n.has_color && mesh.materials.size() == 1) mesh.materials[0].base_color = n.color;
  return mesh;
}

Mesh CadAssembly::Flatten() const {
  Mesh out;
  out.source = source;
  out.warnings = warnings;
  for (int leaf : Leaves()) {
    const Mesh part = PartMesh(leaf);
    const Eigen::Isometry3f x = nodes[static_cast<size_t>(leaf)].assembly_from_node.cast<float>();
    const int material_base = static_cast<int>(out.materials.size());
    out.materials.insert(out.materials.end(), part.materials.begin(), part.materials.end());
    for (MeshPrimitive p : part.primitives) {
      for (auto& q : p.positions) q = x * q;
      for (auto& n : p.normals) n = x.linear() * n;
      if (p.material >= 0) p.material += material_base;
      out.primitives.push_back(std::move(p));
    }
  }
  return out;
}

bool IsCadFile(const std::string& path) {
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  return ext == ".step" || ext == ".stp" || ext == ".p21" || ext == ".iges" || ext == ".igs";
}

std::string CadUnitName(double unit_m) {
  static const std::pair<double, const char*> kNames[] = {
      {1e-6, "um"}, {0.001, "mm"}, {0.01, "cm"}, {0.1, "dm"}, {1.0, "m"}, {0.0254, "in"}, {0.3048, "ft"}};
  for (const auto& [m, name] : kNames)
    if (std::abs(unit_m - m) < 1e-12 * std::max(1.0, m)) return name;
  char s[32];
  std::snprintf(s, sizeof s, "%g m", unit_m);
  return s;
}

double CadUnitMetres(const std::string& name) { return UnitFromFileName(name); }

CadAssembly LoadCad(const std::string& path, const CadOptions& options) {
  namespace fs = std::filesystem;
  const SourceLocation where{path, 0, 0, ""};
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(where, "CAD file not found");
  if (fs::file_size(path, ec) == 0) throw InputError(where, "the CAD file is empty (0 bytes)");
  if (!IsCadFile(path)) throw InputError(where, "not a CAD file this reader knows (.step .stp .p21 .iges .igs)");
  if (!(options.deviation_mm > 0) || !(options.angle_deg > 0) || options.angle_deg > 90)
    throw InputError(where, "the tessellation needs a deviation over 0 mm and an angle from 0 to 90 degrees");
  if (!(options.timeout_s > 0)) throw InputError(where, "the CAD reader needs a timeout over 0 s");

  Fnv1a key;
  key.AddFile(path);
  key.Add(&kCacheVersion, sizeof kCacheVersion);
  key.Add(&options.deviation_mm, sizeof options.deviation_mm);
  key.Add(&options.angle_deg, sizeof options.angle_deg);
  key.Add(&options.unit_m, sizeof options.unit_m);
  const std::string cache_dir = options.cache_dir.empty() ? DefaultCacheDir() + "/cad" : options.cache_dir;
  const std::string cached = cache_dir + "/" + key.Hex() + ".sarcad";
  CadAssembly a;
  bool have = false;
  if (options.use_cache && fs::is_regular_file(cached, ec)) {
    try {
      a = Deserialize(ReadFile(cached), path);
      a.from_cache = true;
      have = true;
    } catch (const std::exception&) {
      // A damaged or old cache file: read the CAD file again (and replace it below).
    }
  }
  if (!have) {
    const std::string reply = RunBounded(path, options);
    if (reply[0] == 'E') throw InputError(where, reply.substr(1));
    try {
      a = Deserialize(std::string_view(reply).substr(1), path);
    } catch (const std::exception& e) {
      throw InputError(where, std::string("the CAD reader's answer is damaged: ") + e.what());
    }
  }
  // Plausibility of the unit: a part on a workbench is neither a dust grain nor a building.
  Eigen::AlignedBox3d box;
  for (int leaf : a.Leaves()) {
    const CadNode& n = a.nodes[static_cast<size_t>(leaf)];
    for (const MeshPrimitive& p : a.shapes[static_cast<size_t>(n.shape)].mesh.primitives)
      for (const auto& q : p.positions) box.extend(n.assembly_from_node * q.cast<double>());
  }
  if (box.isEmpty())
    throw InputError(where, "the file holds no surface to show (no solid, shell or face; an empty assembly?)");
  const double size = box.sizes().maxCoeff();
  if (size < 1e-4 || size > 20.0) {
    char s[320];
    std::snprintf(s,
                  sizeof s,
                  "the %s is %.4g mm across in the unit the file says (%s): almost always a wrong unit written "
                  "by the CAD tool; give the file's true unit (CadOptions::unit_m, --unit)",
                  a.Leaves().size() > 1 ? "assembly" : "part",
                  size * 1000,
                  a.unit.empty() ? "none given" : a.unit.c_str());
    throw InputError(where, s);
  }
  // A part a few deviations across is all chords: it is either tiny or in a wrong unit.
  if (size * 1000 < 10 * options.deviation_mm) {
    char s[240];
    std::snprintf(s,
                  sizeof s,
                  "the %s is only %.3g mm across, against a deviation of %.3g mm: is its unit (%s) right? (--unit)",
                  a.Leaves().size() > 1 ? "assembly" : "part",
                  size * 1000,
                  options.deviation_mm,
                  a.unit.empty() ? "none given" : a.unit.c_str());
    a.warnings.emplace_back(s);
  }
  if (!have && options.use_cache) {
    try {
      WriteFileAtomically(cached, Serialize(a));
    } catch (const std::exception&) {
      // A cache that cannot be written only costs time.
    }
  }
  return a;
}

}  // namespace sar
