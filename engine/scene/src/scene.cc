#include "sar/scene/scene.h"

#include <map>

#include "sar/core/paths.h"
#include "sar/core/yaml.h"

namespace sar {

gfx::Shading ParseShading(const std::string& name, const SourceLocation& where) {
  if (name == "unlit") return gfx::Shading::kUnlit;
  if (name == "lit") return gfx::Shading::kLit;
  if (name == "wireframe") return gfx::Shading::kWireframe;
  if (name == "outline") return gfx::Shading::kOutline;
  throw InputError(where, UnknownValueMessage("shading", name, {"unlit", "lit", "wireframe", "outline"}));
}

namespace {

Eigen::Vector4f ParseColor(const YamlNode& n) {
  if (!n.IsSequence()) n.Fail("expected a colour [r, g, b] or [r, g, b, a] with values 0..1");
  const size_t count = n.Items().size();
  if (count != 3 && count != 4) n.Fail("expected a colour [r, g, b] or [r, g, b, a] with values 0..1");
  const std::vector<double> v = n.AsDoubles(count);
  for (double x : v) {
    if (x < 0 || x > 1) n.Fail("colour values must lie between 0 and 1");
  }
  return {static_cast<float>(v[0]),
          static_cast<float>(v[1]),
          static_cast<float>(v[2]),
          count == 4 ? static_cast<float>(v[3]) : 1.0f};
}

}  // namespace

Scene LoadScene(const std::string& path) {
  const YamlNode root = YamlNode::LoadFile(path);
  root.CheckKeys({"version", "background", "objects"});
  root.CheckVersion(Scene::kVersion);
  Scene scene;
  scene.source = path;
  if (auto bg = root.Find("background")) scene.background = ParseColor(*bg);
  std::map<std::string, std::shared_ptr<const Mesh>> loaded;  // one copy of a mesh used twice
  for (const YamlNode& o : root["objects"].Items()) {
    o.CheckKeys({"name",
                 "mesh",
                 "scale",
                 "workbench_from_object",
                 "shading",
                 "color",
                 "vertex_colors",
                 "textures",
                 "visible",
                 "ambient"});
    SceneObject obj;
    obj.name = o.Get<std::string>("name", "object " + std::to_string(scene.objects.size()));
    const YamlNode mesh_node = o["mesh"];
    const std::string mesh_path = ResolveBeside(path, mesh_node.AsString());
    auto& mesh = loaded[mesh_path];
    if (!mesh) {
      try {
        mesh = std::make_shared<const Mesh>(LoadMesh(mesh_path));
      } catch (const InputError& e) {
        mesh_node.Fail(std::string("cannot use this mesh: ") + e.what());
      }
    }
    obj.mesh = mesh;
    if (auto s = o.Find("scale")) {
      obj.scale = s->AsDouble();
      if (!(obj.scale > 0)) s->Fail("scale must be positive");
    }
    if (auto p = o.Find("workbench_from_object")) obj.workbench_from_object = ParsePose(*p);
    if (auto s = o.Find("shading")) obj.style.shading = ParseShading(s->AsString(), s->Location());
    if (auto c = o.Find("color")) obj.style.color = ParseColor(*c);
    obj.style.use_vertex_colors = o.Get<bool>("vertex_colors", true);
    obj.style.use_textures = o.Get<bool>("textures", true);
    obj.style.ambient = static_cast<float>(o.Get<double>("ambient", obj.style.ambient));
    obj.visible = o.Get<bool>("visible", true);
    scene.objects.push_back(obj);
  }
  return scene;
}

}  // namespace sar
