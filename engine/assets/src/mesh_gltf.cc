// glTF 2.0 through tinygltf. Every accessor is bounds-checked before it is read, so a corrupt file
// gives an InputError, never a read past a buffer.
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <cstring>
#include <functional>
#include <sstream>

#include "mesh_loaders.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"

namespace sar::internal {
namespace {

class GltfReader {
 public:
  GltfReader(const tinygltf::Model& model, std::string path) : m_(model), path_(std::move(path)) {}

  [[noreturn]] void Fail(const std::string& what) const { throw InputError({path_, 0, 0, ""}, what); }

  // Reads accessor `index` as floats, `components` per element (normalised integers -> 0..1).
  std::vector<float> Floats(int index, int components, const char* what) const {
    const tinygltf::Accessor& a = Accessor(index, what);
    if (tinygltf::GetNumComponentsInType(static_cast<uint32_t>(a.type)) != components) {
      Fail(std::string(what) + ": unexpected element type");
    }
    const int csize = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(a.componentType));
    if (csize <= 0) Fail(std::string(what) + ": unknown component type");
    const uint8_t* base = nullptr;
    size_t stride = 0;
    Locate(a, static_cast<size_t>(csize) * components, what, &base, &stride);
    std::vector<float> out(a.count * components);
    for (size_t i = 0; i < a.count; ++i) {
      const uint8_t* e = base + i * stride;
      for (int c = 0; c < components; ++c) out[i * components + c] = Component(e + c * csize, a, what);
    }
    return out;
  }

  std::vector<uint32_t> Indices(int index) const {
    const tinygltf::Accessor& a = Accessor(index, "indices");
    const int csize = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(a.componentType));
    if (a.type != TINYGLTF_TYPE_SCALAR || csize <= 0) Fail("indices: expected scalar integers");
    const uint8_t* base = nullptr;
    size_t stride = 0;
    Locate(a, static_cast<size_t>(csize), "indices", &base, &stride);
    std::vector<uint32_t> out(a.count);
    for (size_t i = 0; i < a.count; ++i) {
      const uint8_t* e = base + i * stride;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          out[i] = *e;
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t v;
          std::memcpy(&v, e, 2);
          out[i] = v;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
          std::memcpy(&out[i], e, 4);
          break;
        default:
          Fail("indices: component type must be an unsigned integer");
      }
    }
    return out;
  }

 private:
  const tinygltf::Accessor& Accessor(int index, const char* what) const {
    if (index < 0 || index >= static_cast<int>(m_.accessors.size()))
      Fail(std::string(what) + ": accessor out of range");
    const tinygltf::Accessor& a = m_.accessors[index];
    if (a.sparse.isSparse) Fail(std::string(what) + ": sparse accessors are not supported");
    return a;
  }

  void Locate(
      const tinygltf::Accessor& a, size_t element_size, const char* what, const uint8_t** base, size_t* stride) const {
    if (a.bufferView < 0 || a.bufferView >= static_cast<int>(m_.bufferViews.size())) {
      Fail(std::string(what) + ": accessor has no valid bufferView");
    }
    const tinygltf::BufferView& v = m_.bufferViews[a.bufferView];
    if (v.buffer < 0 || v.buffer >= static_cast<int>(m_.buffers.size())) Fail(std::string(what) + ": bad buffer");
    const std::vector<unsigned char>& data = m_.buffers[v.buffer].data;
    *stride = v.byteStride ? v.byteStride : element_size;
    const size_t start = v.byteOffset + a.byteOffset;
    const size_t end = a.count == 0 ? start : start + *stride * (a.count - 1) + element_size;
    if (end > v.byteOffset + v.byteLength || end > data.size() || *stride < element_size) {
      Fail(std::string(what) + ": accessor reads past its buffer (truncated or corrupt file)");
    }
    *base = data.data() + start;
  }

  float Component(const uint8_t* p, const tinygltf::Accessor& a, const char* what) const {
    switch (a.componentType) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float f;
        std::memcpy(&f, p, 4);
        return f;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return a.normalized ? *p / 255.0f : *p;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t v;
        std::memcpy(&v, p, 2);
        return a.normalized ? v / 65535.0f : v;
      }
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        const auto v = static_cast<int8_t>(*p);
        return a.normalized ? std::max(v / 127.0f, -1.0f) : v;
      }
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        int16_t v;
        std::memcpy(&v, p, 2);
        return a.normalized ? std::max(v / 32767.0f, -1.0f) : v;
      }
      default:
        Fail(std::string(what) + ": unsupported component type");
    }
  }

  const tinygltf::Model& m_;
  std::string path_;
};

Eigen::Matrix4f LocalMatrix(const tinygltf::Node& n) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  if (n.matrix.size() == 16) {
    for (int i = 0; i < 16; ++i) m(i % 4, i / 4) = static_cast<float>(n.matrix[i]);  // column-major
    return m;
  }
  Eigen::Affine3f t = Eigen::Affine3f::Identity();
  if (n.translation.size() == 3) t.translate(Eigen::Vector3f(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4) {
    t.rotate(Eigen::Quaternionf(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  }
  if (n.scale.size() == 3) t.scale(Eigen::Vector3f(n.scale[0], n.scale[1], n.scale[2]));
  return t.matrix();
}

std::vector<uint32_t> TriangleIndices(int mode, std::vector<uint32_t> idx) {
  if (mode == TINYGLTF_MODE_TRIANGLES || mode == -1) return idx;
  std::vector<uint32_t> out;
  for (size_t i = 2; i < idx.size(); ++i) {
    if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      if (i % 2 == 0)
        out.insert(out.end(), {idx[i - 2], idx[i - 1], idx[i]});
      else
        out.insert(out.end(), {idx[i - 1], idx[i - 2], idx[i]});
    } else {  // fan
      out.insert(out.end(), {idx[0], idx[i - 1], idx[i]});
    }
  }
  return out;
}

Image ToRgba(const tinygltf::Image& src) {
  Image img(src.width, src.height);
  const int c = src.component;
  const size_t n = static_cast<size_t>(src.width) * src.height;
  const int bytes = src.bits == 16 ? 2 : 1;
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 4; ++k) {
      const int ch = k < c ? k : (k == 3 ? -1 : c - 1);  // grey -> rgb, no alpha -> 255
      img.rgba[i * 4 + k] = ch < 0 ? 255 : src.image[(i * c + ch) * bytes + (bytes - 1)];
    }
  }
  return img;
}

}  // namespace

Mesh LoadGltf(const std::string& path) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  const bool binary =
      path.size() >= 4 && (path.substr(path.size() - 4) == ".glb" || path.substr(path.size() - 4) == ".GLB");
  const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                         : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  if (!ok) {
    throw InputError({path, 0, 0, ""}, "cannot read glTF: " + (err.empty() ? std::string("unknown error") : err));
  }
  GltfReader r(model, path);
  Mesh mesh;
  if (!warn.empty()) mesh.warnings.push_back(warn);

  std::vector<int> texture_of_image(model.images.size(), -1);
  for (const tinygltf::Material& m : model.materials) {
    MeshMaterial mat;
    mat.name = m.name;
    const auto& f = m.pbrMetallicRoughness.baseColorFactor;
    if (f.size() == 4) mat.base_color = Eigen::Vector4f(f[0], f[1], f[2], f[3]);
    const int tex = m.pbrMetallicRoughness.baseColorTexture.index;
    if (tex >= 0 && tex < static_cast<int>(model.textures.size())) {
      const int src = model.textures[tex].source;
      if (src >= 0 && src < static_cast<int>(model.images.size()) && !model.images[src].image.empty() &&
          model.images[src].width > 0) {
        if (texture_of_image[src] < 0) {
          texture_of_image[src] = static_cast<int>(mesh.textures.size());
          mesh.textures.push_back(ToRgba(model.images[src]));
        }
        mat.texture = texture_of_image[src];
      } else {
        mesh.warnings.push_back("material '" + m.name + "': base colour texture could not be loaded");
      }
    }
    mesh.materials.push_back(mat);
  }

  std::function<void(int, const Eigen::Matrix4f&, int)> visit =
      [&](int node_index, const Eigen::Matrix4f& parent, int depth) {
        if (node_index < 0 || node_index >= static_cast<int>(model.nodes.size())) r.Fail("node index out of range");
        if (depth > 64) r.Fail("node hierarchy is deeper than 64 levels (recursive nodes?)");
        const tinygltf::Node& node = model.nodes[node_index];
        const Eigen::Matrix4f world = parent * LocalMatrix(node);
        const Eigen::Matrix3f normal_matrix = world.topLeftCorner<3, 3>().inverse().transpose();
        if (node.mesh >= 0) {
          if (node.mesh >= static_cast<int>(model.meshes.size())) r.Fail("mesh index out of range");
          for (const tinygltf::Primitive& prim : model.meshes[node.mesh].primitives) {
            if (prim.mode != -1 && prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
                prim.mode != TINYGLTF_MODE_TRIANGLE_FAN) {
              mesh.warnings.push_back("skipped a primitive of points or lines");
              continue;
            }
            auto pos_it = prim.attributes.find("POSITION");
            if (pos_it == prim.attributes.end()) r.Fail("primitive without POSITION");
            MeshPrimitive p;
            const std::vector<float> pos = r.Floats(pos_it->second, 3, "POSITION");
            for (size_t i = 0; i + 2 < pos.size(); i += 3) {
              const Eigen::Vector4f v = world * Eigen::Vector4f(pos[i], pos[i + 1], pos[i + 2], 1);
              p.positions.push_back(v.head<3>());
            }
            if (auto it = prim.attributes.find("NORMAL"); it != prim.attributes.end()) {
              const std::vector<float> n = r.Floats(it->second, 3, "NORMAL");
              for (size_t i = 0; i + 2 < n.size(); i += 3) {
                p.normals.push_back(normal_matrix * Eigen::Vector3f(n[i], n[i + 1], n[i + 2]));
              }
            }
            if (auto it = prim.attributes.find("COLOR_0"); it != prim.attributes.end()) {
              const int comps =
                  tinygltf::GetNumComponentsInType(static_cast<uint32_t>(model.accessors.at(it->second).type));
              const std::vector<float> c = r.Floats(it->second, comps == 3 ? 3 : 4, "COLOR_0");
              for (size_t i = 0; i < c.size(); i += comps == 3 ? 3 : 4) {
                p.colors.emplace_back(c[i], c[i + 1], c[i + 2], comps == 3 ? 1.0f : c[i + 3]);
              }
            }
            if (auto it = prim.attributes.find("TEXCOORD_0"); it != prim.attributes.end()) {
              const std::vector<float> t = r.Floats(it->second, 2, "TEXCOORD_0");
              for (size_t i = 0; i + 1 < t.size(); i += 2) p.uvs.emplace_back(t[i], t[i + 1]);
            }
            std::vector<uint32_t> idx;
            if (prim.indices >= 0) {
              idx = r.Indices(prim.indices);
            } else {
              for (uint32_t i = 0; i < p.positions.size(); ++i) idx.push_back(i);
            }
            p.indices = TriangleIndices(prim.mode, std::move(idx));
            p.material = prim.material < static_cast<int>(mesh.materials.size()) ? prim.material : -1;
            mesh.primitives.push_back(std::move(p));
          }
        }
        for (int child : node.children) visit(child, world, depth + 1);
      };

  std::vector<int> roots;
  if (!model.scenes.empty()) {
    const int s =
        model.defaultScene >= 0 && model.defaultScene < static_cast<int>(model.scenes.size()) ? model.defaultScene : 0;
    roots = model.scenes[s].nodes;
  } else {  // no scene: every node that is nobody's child
    std::vector<bool> is_child(model.nodes.size(), false);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && c < static_cast<int>(is_child.size())) is_child[c] = true;
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!is_child[i]) roots.push_back(static_cast<int>(i));
  }
  for (int root : roots) visit(root, Eigen::Matrix4f::Identity(), 0);
  return mesh;
}

}  // namespace sar::internal

namespace sar {

void SaveGlb(const std::string& path, const Mesh& mesh) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "sar (spatial AR projector runtime)";
  tinygltf::Buffer buffer;
  auto add_view = [&](const void* data, size_t bytes, int target) {
    while (buffer.data.size() % 4) buffer.data.push_back(0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = buffer.data.size();
    v.byteLength = bytes;
    v.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    buffer.data.insert(buffer.data.end(), p, p + bytes);
    model.bufferViews.push_back(v);
    return static_cast<int>(model.bufferViews.size() - 1);
  };
  auto add_accessor = [&](int view, int component, int type, size_t count) {
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = component;
    a.type = type;
    a.count = count;
    model.accessors.push_back(a);
    return static_cast<int>(model.accessors.size() - 1);
  };
  // Textures as embedded PNG images (one sampler: linear, clamped, no mipmaps).
  for (const Image& image : mesh.textures) {
    const std::string png = EncodePng(image);
    tinygltf::Image img;
    img.mimeType = "image/png";
    img.bufferView = add_view(png.data(), png.size(), 0);
    model.images.push_back(img);
    tinygltf::Texture tex;
    tex.source = static_cast<int>(model.images.size() - 1);
    tex.sampler = 0;
    model.textures.push_back(tex);
  }
  if (!mesh.textures.empty()) {
    tinygltf::Sampler sampler;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.wrapS = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    sampler.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    model.samplers.push_back(sampler);
  }
  for (const MeshMaterial& m : mesh.materials) {
    tinygltf::Material mat;
    mat.name = m.name;
    mat.pbrMetallicRoughness.baseColorFactor = {m.base_color[0], m.base_color[1], m.base_color[2], m.base_color[3]};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 1.0;
    if (m.texture >= 0 && m.texture < static_cast<int>(mesh.textures.size())) {
      mat.pbrMetallicRoughness.baseColorTexture.index = m.texture;
    }
    model.materials.push_back(mat);
  }
  tinygltf::Mesh gmesh;
  for (const MeshPrimitive& p : mesh.primitives) {
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    const int pa = add_accessor(add_view(p.positions.data(), p.positions.size() * 12, TINYGLTF_TARGET_ARRAY_BUFFER),
                                TINYGLTF_COMPONENT_TYPE_FLOAT,
                                TINYGLTF_TYPE_VEC3,
                                p.positions.size());
    Eigen::AlignedBox3f box;
    for (const auto& v : p.positions) box.extend(v);
    model.accessors[pa].minValues = {box.min().x(), box.min().y(), box.min().z()};
    model.accessors[pa].maxValues = {box.max().x(), box.max().y(), box.max().z()};
    prim.attributes["POSITION"] = pa;
    if (p.normals.size() == p.positions.size()) {
      prim.attributes["NORMAL"] =
          add_accessor(add_view(p.normals.data(), p.normals.size() * 12, TINYGLTF_TARGET_ARRAY_BUFFER),
                       TINYGLTF_COMPONENT_TYPE_FLOAT,
                       TINYGLTF_TYPE_VEC3,
                       p.normals.size());
    }
    if (p.colors.size() == p.positions.size()) {
      prim.attributes["COLOR_0"] =
          add_accessor(add_view(p.colors.data(), p.colors.size() * 16, TINYGLTF_TARGET_ARRAY_BUFFER),
                       TINYGLTF_COMPONENT_TYPE_FLOAT,
                       TINYGLTF_TYPE_VEC4,
                       p.colors.size());
    }
    if (p.uvs.size() == p.positions.size()) {
      prim.attributes["TEXCOORD_0"] =
          add_accessor(add_view(p.uvs.data(), p.uvs.size() * 8, TINYGLTF_TARGET_ARRAY_BUFFER),
                       TINYGLTF_COMPONENT_TYPE_FLOAT,
                       TINYGLTF_TYPE_VEC2,
                       p.uvs.size());
    }
    prim.indices = add_accessor(add_view(p.indices.data(), p.indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                                TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                                TINYGLTF_TYPE_SCALAR,
                                p.indices.size());
    prim.material = p.material;
    gmesh.primitives.push_back(prim);
  }
  model.buffers.push_back(buffer);
  model.meshes.push_back(gmesh);
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, out, false, true)) {
    throw InputError({path, 0, 0, ""}, "glTF writer failed");
  }
  WriteFileAtomically(path, out.str());
}

}  // namespace sar
