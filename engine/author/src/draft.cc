// Drafting a lesson from a CAD assembly. The rules are in docs/cad.md ("From CAD to lesson").
#include "sar/author/draft.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>

#include "sar/assets/image.h"
#include "sar/assets/mesh.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/recon/outline.h"
#include "sar/scene/picture.h"
#include "sar/scene/scene_renderer.h"

namespace fs = std::filesystem;

namespace sar::author {
namespace {

// A bin's inside (the simulated rig's and the demo lesson's: 140 x 100 mm, walls 40 mm high),
// less a margin for the hand's fingers.
constexpr double kBinInsideX = 0.120, kBinInsideY = 0.080;
// The least a part must add to what the depth sensor sees for a step to end on it: its footprint
// on the bench (as assembled) and its height there. A thinner or smaller part (a 2.5 mm ferrite
// plate, a washer) changes the depth image by little more than the sensor's noise at a bench's
// distance; its step ends on the button, and the draft says so.
constexpr double kVerifiableFootprintM2 = 0.020 * 0.020, kVerifiableHeightM = 0.004;

Pose ToPose(const Eigen::Isometry3d& x) { return Pose(Eigen::Matrix3d(x.linear()), x.translation()); }
Eigen::Isometry3d ToIsometry(const Pose& p) { return Eigen::Isometry3d(p.Matrix()); }

Eigen::Vector3d ParseUp(const std::string& up) {
  static const std::map<std::string, Eigen::Vector3d> kAxes = {{"x", Eigen::Vector3d::UnitX()},
                                                               {"y", Eigen::Vector3d::UnitY()},
                                                               {"z", Eigen::Vector3d::UnitZ()},
                                                               {"-x", -Eigen::Vector3d::UnitX()},
                                                               {"-y", -Eigen::Vector3d::UnitY()},
                                                               {"-z", -Eigen::Vector3d::UnitZ()}};
  const auto it = kAxes.find(up);
  if (it == kAxes.end()) throw InputError({"", 0, 0, "--up"}, "the up axis is x, y, z, -x, -y or -z, not '" + up + "'");
  return it->second;
}

// A lesson name (letters, digits, _ and -) from an instance's name.
std::string MakeName(const std::string& s) {
  std::string out;
  for (char c : s) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
    if (ok) {
      out += c;
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  return out.empty() ? "part" : out;
}

// What the author and the operator will call a unit: the instance's name, else its product's,
// else the file's (with a number when the file has several parts). Names that only number an
// instance (Open CASCADE's writer leaves its NAUO's id, "1") and placeholder product names ("the
// product name", the writer's own name) say nothing.
bool Telling(const std::string& name) {
  if (name.empty() ||
      std::all_of(name.begin(), name.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
    return false;
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* placeholder : {"the product name", "open cascade step translator", "unknown", "noname", "part"})
    if (lower.rfind(placeholder, 0) == 0) return false;
  return true;
}

std::string UnitName(const CadAssembly& cad, int unit, size_t units) {
  const CadNode& n = cad.nodes[static_cast<size_t>(unit)];
  if (Telling(n.name)) return n.name;
  if (Telling(n.product)) return n.product;
  const std::string stem = fs::path(cad.source).stem().string();
  return units == 1 ? stem : stem + "_" + (n.name.empty() ? std::to_string(unit) : n.name);
}

std::string Label(const std::string& name) {
  std::string s = name;
  std::replace(s.begin(), s.end(), '_', ' ');
  return s;
}

std::string Quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string Numbers(std::initializer_list<double> v, int digits) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << "[";
  bool first = true;
  for (double x : v) {
    os << (first ? "" : ", ") << (std::abs(x) < 0.5 * std::pow(10, -digits) ? 0.0 : x);
    first = false;
  }
  return os.str() + "]";
}

std::string PoseYaml(const Pose& p) {
  const Eigen::Vector3d& t = p.translation();
  const Eigen::Quaterniond q = p.rotation().w() < 0 ? Eigen::Quaterniond(-p.rotation().coeffs()) : p.rotation();
  std::string s = "{translation: " + Numbers({t.x(), t.y(), t.z()}, 6);
  if (q.angularDistance(Eigen::Quaterniond::Identity()) > 1e-9)
    s += ", quaternion_wxyz: " + Numbers({q.w(), q.x(), q.y(), q.z()}, 7);
  return s + "}";
}

// `mesh` with every position and normal moved by `to_from_mesh`.
void Transform(Mesh* mesh, const Eigen::Isometry3d& to_from_mesh) {
  const Eigen::Isometry3f x = to_from_mesh.cast<float>();
  for (MeshPrimitive& p : mesh->primitives) {
    for (Eigen::Vector3f& q : p.positions) q = x * q;
    for (Eigen::Vector3f& n : p.normals) n = (x.linear() * n).normalized();
  }
}

// Appends `part`'s primitives and materials to `into`.
void Append(const Mesh& part, Mesh* into) {
  const int materials = static_cast<int>(into->materials.size());
  for (const MeshMaterial& m : part.materials) into->materials.push_back(m);
  for (MeshPrimitive p : part.primitives) {
    if (p.material >= 0) p.material += materials;
    into->primitives.push_back(std::move(p));
  }
}

void Leaves(const CadAssembly& cad, int node, std::vector<int>* out) {
  const CadNode& n = cad.nodes[static_cast<size_t>(node)];
  if (n.children.empty()) {
    if (n.shape >= 0) out->push_back(node);
    return;
  }
  for (int c : n.children) Leaves(cad, c, out);
}

// A unit's mesh in its own frame: a part's, or a sub-assembly's parts where it holds them.
Mesh UnitMesh(const CadAssembly& cad, int unit) {
  std::vector<int> leaves;
  Leaves(cad, unit, &leaves);
  Mesh out;
  out.source = cad.source;
  const Eigen::Isometry3d unit_from_assembly = cad.nodes[static_cast<size_t>(unit)].assembly_from_node.inverse();
  for (int leaf : leaves) {
    Mesh m = cad.PartMesh(leaf);
    Transform(&m, unit_from_assembly * cad.nodes[static_cast<size_t>(leaf)].assembly_from_node);
    Append(m, &out);
  }
  return out;
}

Eigen::AlignedBox3d BoxIn(const Mesh& mesh, const Eigen::Isometry3d& frame_from_mesh) {
  Eigen::AlignedBox3d box;
  for (const MeshPrimitive& p : mesh.primitives)
    for (const Eigen::Vector3f& q : p.positions) box.extend(frame_from_mesh * q.cast<double>());
  return box;
}

}  // namespace

std::vector<int> AssemblyOrder(const CadAssembly& cad,
                               const std::vector<int>& units,
                               int base,
                               const Eigen::Vector3d& up) {
  const std::set<int> wanted(units.begin(), units.end());
  // The lowest point along `up` of everything under a node that is drafted.
  std::map<int, double> lowest;
  std::function<double(int)> low = [&](int node) {
    if (auto it = lowest.find(node); it != lowest.end()) return it->second;
    double h = std::numeric_limits<double>::infinity();
    const CadNode& n = cad.nodes[static_cast<size_t>(node)];
    if (wanted.count(node)) {
      Mesh m = UnitMesh(cad, node);
      for (const MeshPrimitive& p : m.primitives)
        for (const Eigen::Vector3f& q : p.positions) h = std::min(h, up.dot(n.assembly_from_node * q.cast<double>()));
    } else {
      for (int c : n.children) h = std::min(h, low(c));
    }
    lowest[node] = h;
    return h;
  };
  std::vector<int> order;
  std::function<void(int)> visit = [&](int node) {
    if (wanted.count(node)) {
      order.push_back(node);
      return;
    }
    std::vector<int> children = cad.nodes[static_cast<size_t>(node)].children;
    std::stable_sort(children.begin(), children.end(), [&](int a, int b) { return low(a) < low(b) - 1e-3; });
    for (int c : children) visit(c);
  };
  std::vector<int> roots;
  for (size_t i = 0; i < cad.nodes.size(); ++i)
    if (cad.nodes[i].parent < 0) roots.push_back(static_cast<int>(i));
  std::stable_sort(roots.begin(), roots.end(), [&](int a, int b) { return low(a) < low(b) - 1e-3; });
  for (int r : roots) visit(r);
  const auto at = std::find(order.begin(), order.end(), base);
  if (at != order.end()) std::rotate(order.begin(), at, at + 1);
  return order;
}

Draft DraftLesson(const CadAssembly& cad, const DraftOptions& options, SceneRenderer* renderer) {
  const Eigen::Vector3d up = ParseUp(options.up);
  // The units: every part, or the top level's children.
  std::vector<int> units;
  std::vector<int> roots;
  for (size_t i = 0; i < cad.nodes.size(); ++i)
    if (cad.nodes[i].parent < 0) roots.push_back(static_cast<int>(i));
  if (options.subassemblies) {
    for (int r : roots) {
      const CadNode& n = cad.nodes[static_cast<size_t>(r)];
      if (n.children.empty()) {
        units.push_back(r);
      } else {
        units.insert(units.end(), n.children.begin(), n.children.end());
      }
    }
  } else {
    units = cad.Leaves();
  }
  units.erase(std::remove_if(units.begin(), units.end(), [&](int u) { return UnitMesh(cad, u).TriangleCount() == 0; }),
              units.end());
  if (units.empty()) throw InputError({cad.source, 0, 0, ""}, "the assembly has no part with a surface to draft from");

  Draft draft;
  // The base: named, or the largest.
  int base = -1;
  if (!options.base.empty()) {
    for (int u : units) {
      const CadNode& n = cad.nodes[static_cast<size_t>(u)];
      if (n.name == options.base || n.product == options.base || cad.Path(u) == options.base ||
          MakeName(UnitName(cad, u, units.size())) == options.base)
        base = u;
    }
    if (base < 0) {
      std::string names;
      for (int u : units) names += (names.empty() ? "" : ", ") + cad.Path(u);
      throw InputError({cad.source, 0, 0, "--base"}, "no part named '" + options.base + "' (there are: " + names + ")");
    }
  } else {
    double largest = -1;
    for (int u : units) {
      const Eigen::AlignedBox3d box = BoxIn(UnitMesh(cad, u), cad.nodes[static_cast<size_t>(u)].assembly_from_node);
      const double v = box.sizes().prod();
      if (v > largest) largest = v, base = u;
    }
  }
  const std::vector<int> order = AssemblyOrder(cad, units, base, up);

  // The bench from the assembly: `up` to z, the fixture's turn, the base's footprint centred on
  // the fixture and its lowest point on the bench.
  const Eigen::Quaterniond level = Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ());
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(options.fixture_rotation_deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
  Eigen::Isometry3d workbench_from_assembly = Eigen::Isometry3d::Identity();
  workbench_from_assembly.linear() = (turn * level).toRotationMatrix();
  const CadNode& base_node = cad.nodes[static_cast<size_t>(base)];
  const Mesh base_mesh = UnitMesh(cad, base);
  const Eigen::AlignedBox3d base_box = BoxIn(base_mesh, workbench_from_assembly * base_node.assembly_from_node);
  workbench_from_assembly.pretranslate(Eigen::Vector3d(options.fixture_xy.x() - base_box.center().x(),
                                                       options.fixture_xy.y() - base_box.center().y(),
                                                       -base_box.min().z()));
  const Pose workbench_from_base = ToPose(workbench_from_assembly * base_node.assembly_from_node);

  fs::create_directories(options.out_dir + "/parts");
  fs::create_directories(options.out_dir + "/outlines");
  fs::create_directories(options.out_dir + "/images");
  std::set<std::string> names = {"fixture", "inspection"};
  std::vector<Mesh> meshes;
  int in_bins = 0;
  for (int u : order) {
    const CadNode& n = cad.nodes[static_cast<size_t>(u)];
    DraftPart p;
    p.path = cad.Path(u);
    const std::string said = MakeName(UnitName(cad, u, order.size()));
    p.name = said;
    for (int k = 2; !names.insert(p.name).second; ++k) p.name = said + "_" + std::to_string(k);
    p.mesh = "parts/" + p.name + ".glb";
    p.outline = "outlines/" + p.name + ".glb";
    p.base_from_part = ToPose(base_node.assembly_from_node.inverse() * n.assembly_from_node);
    Mesh mesh = UnitMesh(cad, u);
    mesh.source = options.out_dir + "/" + p.mesh;
    p.size_m = mesh.Bounds().sizes().cast<double>();
    SaveGlb(options.out_dir + "/" + p.mesh, mesh);
    // The inspection outline (sar outline's): edges a 25th of the part's size or finer, and
    // some 20k triangles at most, so that a small part's outline stays a few hundred kB.
    recon::OutlineOptions outline;
    double area = 0;
    for (const MeshPrimitive& q : mesh.primitives)
      for (size_t t = 0; t + 2 < q.indices.size(); t += 3)
        area += 0.5 * (q.positions[q.indices[t + 1]] - q.positions[q.indices[t]])
                          .cross(q.positions[q.indices[t + 2]] - q.positions[q.indices[t]])
                          .norm();
    const double size = p.size_m.maxCoeff();
    outline.max_edge_m = std::clamp(std::max(size / 25, std::sqrt(area / 1e4)), 0.0005, 0.02);
    outline.radius_m = std::clamp(size / 25, 0.001, 0.02);
    SaveGlb(options.out_dir + "/" + p.outline,
            recon::ToMesh(recon::ComputeOutline(mesh, outline), p.name + "_outline"));
    // Bins: the parts after the base, by turns left and right, when they lie in one.
    const bool fits =
        std::max(p.size_m.x(), p.size_m.y()) <= kBinInsideX && std::min(p.size_m.x(), p.size_m.y()) <= kBinInsideY;
    if (options.bins && u != base) {
      if (fits) {
        p.bin = in_bins++ % 2 == 0 ? "left" : "right";
      } else {
        draft.notes.push_back(
            p.name + " is too big for a bin (" + std::to_string(static_cast<int>(p.size_m.x() * 1000)) + " x " +
            std::to_string(static_cast<int>(p.size_m.y() * 1000)) + " mm): it has no bin; say where it lies");
      }
    }
    // Can the depth sensor see it in place? Its box as assembled, on the bench.
    const Eigen::AlignedBox3d on_bench =
        BoxIn(mesh, workbench_from_assembly * cad.nodes[static_cast<size_t>(u)].assembly_from_node);
    p.verifiable = on_bench.sizes().x() * on_bench.sizes().y() >= kVerifiableFootprintM2 &&
                   on_bench.sizes().z() >= kVerifiableHeightM;
    if (u == base && !p.verifiable)
      draft.notes.push_back(p.name + " is too small for the depth sensor to find: it is not tracked (track: false)");
    if (u != base && !p.verifiable)
      draft.notes.push_back(p.name + " is too small or thin for the depth sensor to see it in place (" +
                            std::to_string(static_cast<int>(std::lround(on_bench.sizes().x() * 1000))) + " x " +
                            std::to_string(static_cast<int>(std::lround(on_bench.sizes().y() * 1000))) + " x " +
                            std::to_string(static_cast<int>(std::lround(on_bench.sizes().z() * 1000))) +
                            " mm on the bench): its step ends on the button");
    draft.parts.push_back(p);
    meshes.push_back(std::move(mesh));
  }

  // The pictures: the assembly so far from the front right and above, the step's part yellow.
  std::vector<std::string> pictures(draft.parts.size());
  if (renderer) {
    Eigen::AlignedBox3f all;
    std::vector<Eigen::Isometry3d> workbench_from_part;
    for (const DraftPart& p : draft.parts) {
      workbench_from_part.push_back(ToIsometry(workbench_from_base * p.base_from_part));
    }
    for (size_t i = 0; i < meshes.size(); ++i) all.extend(BoxIn(meshes[i], workbench_from_part[i]).cast<float>());
    const View view = PictureView(all);
    for (size_t k = 0; k < draft.parts.size(); ++k) {
      Scene scene;
      scene.background = {0.93f, 0.93f, 0.90f, 1.0f};
      for (size_t i = 0; i <= k; ++i) {
        SceneObject o;
        o.name = draft.parts[i].name;
        o.mesh = std::make_shared<const Mesh>(meshes[i]);
        o.workbench_from_object = Pose::FromMatrix(workbench_from_part[i].matrix());
        o.style.shading = gfx::Shading::kLit;
        o.style.ambient = 0.6f;
        o.style.color = i == k ? Eigen::Vector4f(1.0f, 0.8f, 0.1f, 1.0f) : Eigen::Vector4f(0.8f, 0.8f, 0.8f, 1.0f);
        scene.objects.push_back(o);
      }
      pictures[k] = "images/step_" + ZeroPadded(k + 1, 2) + "_" + draft.parts[k].name + ".png";
      SavePng(options.out_dir + "/" + pictures[k], renderer->Render(scene, view));
    }
  }

  // The lesson.
  const DraftPart& b = draft.parts.front();
  const CadNode& root = cad.nodes[static_cast<size_t>(roots.front())];
  std::string product = Telling(root.name) ? root.name : Telling(root.product) ? root.product : "";
  if (product.empty()) product = fs::path(cad.source).stem().string();
  std::ostringstream y;
  y << "# Drafted by `sar author new` from " << cad.source << " (" << cad.format << ", unit " << cad.unit
    << (cad.unit_m > 0 ? ", read as " + CadUnitName(cad.unit_m) : "") << "; " << draft.parts.size() << " parts).\n"
    << "# Edit the step order, the texts, the bins and the highlights; docs/cad.md says what the draft holds.\n"
    << "version: 1\n\nmeta:\n"
    << "  title: " << Quoted(product + ": assembly") << "\n"
    << "  product: " << Quoted(product) << "\n"
    << "  author: " << Quoted("drafted from " + fs::path(cad.source).filename().string()) << "\n"
    << "  revision: draft\n  language: en\n\n";
  y << "layout:\n  panels:\n"
    << "    - {name: counter, kind: counter, centre: [-0.33, 0.60], size_mm: [260, 34], text_mm: 16}\n"
    << "    - {name: instructions, kind: text, centre: [-0.33, 0.38], size_mm: [290, 250], text_mm: 13, title_mm: 18}\n"
    << "    - {name: picture, kind: image, centre: [0.34, 0.45], size_mm: [260, 195]}\n"
    << "    - {name: status, kind: status, centre: [0.0, 0.66], size_mm: [420, 30], text_mm: 14}\n"
    << "  buttons:\n"
    << "    - {name: previous, action: previous, centre: [-0.11, 0.05], size_mm: [36, 36]}\n"
    << "    - {name: next, action: next, centre: [0.11, 0.05], size_mm: [36, 36]}\n";
  if (in_bins > 0)
    y << "  bins:\n"
      << "    - {name: left, label: the left bin, centre: [-0.45, 0.0], size_mm: [140, 100], height_mm: 40}\n"
      << "    - {name: right, label: the right bin, centre: [0.45, 0.0], size_mm: [140, 100], height_mm: 40}\n";
  y << "\nparts:\n"
    << "  # The base part, where the fixture holds it; the fixture itself, a frame never tracked.\n"
    << "  - name: " << b.name << "\n    mesh: " << b.mesh
    << (b.verifiable ? ""
                     : "\n    # Too small for the depth sensor to find: what is drawn on it stays where the fixture "
                       "holds it.\n    track: false")
    << "\n    workbench_from_part: " << PoseYaml(workbench_from_base)
    << "\n  - name: fixture\n    track: false\n    workbench_from_part: " << PoseYaml(workbench_from_base) << "\n"
    << "  # The parts, where the assembly has them on the base part.\n";
  for (size_t i = 1; i < draft.parts.size(); ++i) {
    const DraftPart& p = draft.parts[i];
    y << "  - name: " << p.name << "  # " << p.path << "\n    mesh: " << p.mesh
      << "\n    assembled: {relative_to: " << b.name << ", pose: " << PoseYaml(p.base_from_part) << "}\n";
    if (!p.bin.empty()) y << "    bin: " << p.bin << "\n";
  }
  y << "\nsteps:\n";
  auto images = [&](size_t k) { return pictures[k].empty() ? std::string() : "    images: [" + pictures[k] + "]\n"; };
  y << "  - id: " << b.name << "\n    title: " << Quoted("1. Place the " + Label(b.name)) << "\n"
    << "    text: |\n      Put the " << Label(b.name)
    << " into the fixture. The green outline shows where it belongs.\n\n"
    << "      (Draft: say which way round it goes, and what holds it.)\n"
    << images(0) << "    models:\n      - {mesh: " << b.mesh
    << ", relative_to: fixture, shading: outline, color: [0.1, 1.0, 0.2]}\n";
  for (size_t i = 1; i < draft.parts.size(); ++i) {
    const DraftPart& p = draft.parts[i];
    const Eigen::AlignedBox3d box = BoxIn(meshes[i], ToIsometry(p.base_from_part));
    const Eigen::Vector3d c = box.center(), s = box.sizes() * 1000 + Eigen::Vector3d::Constant(10);
    const std::string from = p.bin.empty() ? "where it lies" : (p.bin == "left" ? "the left bin" : "the right bin");
    y << "\n  - id: " << p.name << "\n    title: " << Quoted(std::to_string(i + 1) + ". Fit the " + Label(p.name))
      << "\n"
      << "    text: |\n      Take the " << Label(p.name) << " from " << from
      << " and fit it where the yellow outline shows.\n\n      (Draft: say how it goes on, and what to check.)\n"
      << images(i) << "    models:\n      - {mesh: " << p.mesh << ", relative_to: " << b.name
      << ", pose: " << PoseYaml(p.base_from_part) << ", shading: outline, color: [1.0, 0.8, 0.1], blink_hz: 1.5}\n"
      << "    highlights:\n      - {kind: box, relative_to: " << b.name
      << ", pose: {translation: " << Numbers({c.x(), c.y(), c.z()}, 6)
      << "}, size_mm: " << Numbers({s.x(), s.y(), s.z()}, 1) << ", color: [1.0, 0.8, 0.1]}\n"
      << (p.verifiable ? "    confirm: {part: " + p.name + ", within_mm: 2, within_deg: 4}\n"
                       : "    # Too small or thin for the depth sensor to see it in place: the step ends on \">\".\n");
  }
  y << "\n  - id: inspection\n    title: "
    << Quoted(std::to_string(draft.parts.size() + 1) + ". Inspect the " + product)
    << "\n    text: |\n      Compare the " << product << " with the green outline. Every edge must match.\n\n"
    << "      Press \">\" to finish.\n    models:\n";
  for (const DraftPart& p : draft.parts)
    y << "      - {mesh: " << p.outline << ", relative_to: " << b.name << ", pose: " << PoseYaml(p.base_from_part)
      << ", shading: unlit}\n";
  draft.lesson = options.out_dir + "/lesson.yaml";
  WriteFileAtomically(draft.lesson, y.str());
  for (const std::string& w : cad.warnings) draft.notes.push_back("the CAD file: " + w);
  return draft;
}

}  // namespace sar::author
