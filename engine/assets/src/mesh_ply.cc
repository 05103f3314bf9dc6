// PLY (ASCII and binary, either byte order), read here rather than through assimp: assimp 5.2's
// PLY reader loops forever or aborts on truncated files, and PLY is what depth scans are saved as.
// Every read is bounds-checked; element counts are checked against the file size before any
// allocation.
#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <sstream>

#include "mesh_loaders.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"

namespace sar::internal {
namespace {

enum class Type { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

int SizeOf(Type t) {
  switch (t) {
    case Type::kI8:
    case Type::kU8:
      return 1;
    case Type::kI16:
    case Type::kU16:
      return 2;
    case Type::kI32:
    case Type::kU32:
    case Type::kF32:
      return 4;
    case Type::kF64:
      return 8;
  }
  return 0;
}

bool ParseType(const std::string& s, Type* t) {
  static const std::pair<const char*, Type> kNames[] = {{"char", Type::kI8},
                                                        {"int8", Type::kI8},
                                                        {"uchar", Type::kU8},
                                                        {"uint8", Type::kU8},
                                                        {"short", Type::kI16},
                                                        {"int16", Type::kI16},
                                                        {"ushort", Type::kU16},
                                                        {"uint16", Type::kU16},
                                                        {"int", Type::kI32},
                                                        {"int32", Type::kI32},
                                                        {"uint", Type::kU32},
                                                        {"uint32", Type::kU32},
                                                        {"float", Type::kF32},
                                                        {"float32", Type::kF32},
                                                        {"double", Type::kF64},
                                                        {"float64", Type::kF64}};
  for (const auto& [name, type] : kNames) {
    if (s == name) {
      *t = type;
      return true;
    }
  }
  return false;
}

struct Property {
  std::string name;
  Type type = Type::kF32;
  bool is_list = false;
  Type count_type = Type::kU8;
};

struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Property> properties;
};

class Body {
 public:
  Body(const std::string& path, const std::string& data, size_t offset, int format, int first_line)
      : path_(path), data_(data), pos_(offset), format_(format), line_(first_line) {}

  [[noreturn]] void Fail(const std::string& msg) const {
    throw InputError({path_, format_ == 0 ? line_ : 0, 0, ""}, msg);
  }
  size_t remaining() const { return data_.size() - pos_; }
  bool ascii() const { return format_ == 0; }

  double Read(Type t) {
    if (ascii()) return ReadAscii();
    const int n = SizeOf(t);
    if (remaining() < static_cast<size_t>(n)) Fail("file ends in the middle of the data (truncated?)");
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    const bool swap = (format_ == 2) != (std::endian::native == std::endian::big);
    if (swap) std::reverse(b, b + n);
    switch (t) {
      case Type::kI8:
        return static_cast<int8_t>(b[0]);
      case Type::kU8:
        return b[0];
      case Type::kI16: {
        int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case Type::kU16: {
        uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case Type::kI32: {
        int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::kU32: {
        uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::kF32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::kF64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }

 private:
  double ReadAscii() {
    while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) {
      if (data_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= data_.size()) Fail("file ends in the middle of the data (truncated?)");
    double v = 0;
    const char* begin = data_.data() + pos_;
    const auto [end, ec] = std::from_chars(begin, data_.data() + data_.size(), v);
    if (ec != std::errc()) Fail("expected a number");
    pos_ += static_cast<size_t>(end - begin);
    return v;
  }

  const std::string& path_;
  const std::string& data_;
  size_t pos_;
  int format_;  // 0 ascii, 1 binary little endian, 2 binary big endian
  int line_;
};

struct Header {
  int format = -1;  // 0 ascii, 1 binary little endian, 2 binary big endian
  std::vector<Element> elements;
  std::vector<int> skipped_lines;  ///< unknown header lines
  size_t body_offset = 0;
  int body_line = 0;  ///< the first line of an ASCII body
};

Header ReadHeader(const std::string& path, const std::string& data) {
  auto fail = [&](int line, const std::string& msg) -> void { throw InputError({path, line, 0, ""}, msg); };
  Header h;
  size_t& pos = h.body_offset;
  int line_no = 0;
  int& format = h.format;
  std::vector<Element>& elements = h.elements;
  std::vector<int>& skipped_header_lines = h.skipped_lines;
  bool ended = false;
  while (!ended) {
    const size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) fail(line_no + 1, "header has no end_header line (truncated, or not a PLY file)");
    std::string line = data.substr(pos, eol - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = eol + 1;
    ++line_no;
    std::istringstream in(line);
    std::string word;
    in >> word;
    if (line_no == 1) {
      if (word != "ply") fail(1, "not a PLY file (first line must be 'ply')");
      continue;
    }
    if (word == "format") {
      std::string f;
      in >> f;
      if (f == "ascii")
        format = 0;
      else if (f == "binary_little_endian")
        format = 1;
      else if (f == "binary_big_endian")
        format = 2;
      else
        fail(line_no, "unknown format '" + f + "'");
    } else if (word == "element") {
      Element e;
      long long count = -1;
      in >> e.name >> count;
      if (!in || count < 0) fail(line_no, "element needs a name and a count");
      e.count = static_cast<size_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) fail(line_no, "property before any element");
      Property p;
      std::string type;
      in >> type;
      if (type == "list") {
        std::string ct, it;
        in >> ct >> it >> p.name;
        p.is_list = true;
        if (!ParseType(ct, &p.count_type) || !ParseType(it, &p.type)) fail(line_no, "unknown list property type");
      } else {
        in >> p.name;
        if (!ParseType(type, &p.type)) fail(line_no, "unknown property type '" + type + "'");
      }
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      ended = true;
    } else if (word != "comment" && word != "obj_info" && !word.empty()) {
      // Some exporters (Blender 2.4x) write free text without "comment"; skip it like others do.
      skipped_header_lines.push_back(line_no);
    }
  }
  if (format < 0) fail(2, "header has no format line");
  h.body_line = line_no + 1;
  return h;
}

// One element's rows: vertices (positions and, when present, normals, colours, texture
// coordinates) and faces (fan-triangulated) into `prim`; other elements are read past.
void ReadElement(const Element& e, Body* body, MeshPrimitive* prim) {
  // Each element takes at least one byte per property (two characters in ASCII): a count
  // larger than the rest of the file is a corrupt header, caught before allocating.
  const size_t min_bytes = std::max<size_t>(1, e.properties.size()) * (body->ascii() ? 2 : 1);
  if (e.count > body->remaining() / min_bytes + 1) body->Fail("element '" + e.name + "' count exceeds the file size");
  const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
  auto index_of = [&](std::initializer_list<const char*> names) {
    for (size_t i = 0; i < e.properties.size(); ++i)
      for (const char* n : names)
        if (e.properties[i].name == n) return static_cast<int>(i);
    return -1;
  };
  const int ix = index_of({"x"}), iy = index_of({"y"}), iz = index_of({"z"});
  const int inx = index_of({"nx"}), iny = index_of({"ny"}), inz = index_of({"nz"});
  const int ir = index_of({"red", "r"}), ig = index_of({"green", "g"}), ib = index_of({"blue", "b"}),
            ia = index_of({"alpha", "a"});
  const int iu = index_of({"s", "u", "texture_u"}), iv = index_of({"t", "v", "texture_v"});
  const int ifaces = index_of({"vertex_indices", "vertex_index"});
  if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) body->Fail("vertex element lacks x, y or z");
  if (is_vertex) prim->positions.reserve(e.count);
  std::vector<double> values(e.properties.size());
  std::vector<uint32_t> polygon;
  for (size_t n = 0; n < e.count; ++n) {
    for (size_t pi = 0; pi < e.properties.size(); ++pi) {
      const Property& p = e.properties[pi];
      if (!p.is_list) {
        values[pi] = body->Read(p.type);
        continue;
      }
      const double count = body->Read(p.count_type);
      if (count < 0 || count > 1e6) body->Fail("list of " + std::to_string(count) + " entries");
      polygon.clear();
      for (int k = 0; k < static_cast<int>(count); ++k) {
        const double v = body->Read(p.type);
        if (is_face && static_cast<int>(pi) == ifaces) {
          if (v < 0 || v >= static_cast<double>(prim->positions.size())) body->Fail("face index out of range");
          polygon.push_back(static_cast<uint32_t>(v));
        }
      }
      for (size_t k = 2; k < polygon.size(); ++k) {  // fan triangulation
        prim->indices.insert(prim->indices.end(), {polygon[0], polygon[k - 1], polygon[k]});
      }
    }
    if (!is_vertex) continue;
    prim->positions.emplace_back(values[ix], values[iy], values[iz]);
    if (inx >= 0 && iny >= 0 && inz >= 0) prim->normals.emplace_back(values[inx], values[iny], values[inz]);
    if (ir >= 0 && ig >= 0 && ib >= 0) {
      const float scale = e.properties[ir].type == Type::kU8 ? 1.0f / 255 : 1.0f;
      prim->colors.emplace_back(
          values[ir] * scale, values[ig] * scale, values[ib] * scale, ia >= 0 ? values[ia] * scale : 1.0f);
    }
    if (iu >= 0 && iv >= 0) prim->uvs.emplace_back(values[iu], 1.0f - values[iv]);
  }
}

}  // namespace

Mesh LoadPly(const std::string& path) {
  const std::string data = ReadFile(path);
  const Header header = ReadHeader(path, data);
  Body body(path, data, header.body_offset, header.format, header.body_line);
  Mesh mesh;
  for (int l : header.skipped_lines)
    mesh.warnings.push_back("line " + std::to_string(l) + ": unknown header line skipped");
  MeshPrimitive prim;
  for (const Element& e : header.elements) ReadElement(e, &body, &prim);
  mesh.primitives.push_back(std::move(prim));
  return mesh;
}

}  // namespace sar::internal

namespace sar {

void SavePly(const std::string& path, const Mesh& mesh) {
  std::vector<Eigen::Vector3f> pos, nrm;
  std::vector<std::array<uint8_t, 4>> rgba;
  std::vector<uint32_t> idx;
  bool any_color = false;
  for (const MeshPrimitive& p : mesh.primitives) {
    const uint32_t base = static_cast<uint32_t>(pos.size());
    any_color = any_color || !p.colors.empty();
    for (size_t i = 0; i < p.positions.size(); ++i) {
      pos.push_back(p.positions[i]);
      nrm.push_back(i < p.normals.size() ? p.normals[i] : Eigen::Vector3f::Zero());
      const Eigen::Vector4f c = i < p.colors.size() ? p.colors[i] : Eigen::Vector4f::Ones();
      std::array<uint8_t, 4> b;
      for (int k = 0; k < 4; ++k) b[k] = static_cast<uint8_t>(std::lround(std::clamp(c[k], 0.0f, 1.0f) * 255));
      rgba.push_back(b);
    }
    for (uint32_t i : p.indices) idx.push_back(base + i);
  }
  std::ostringstream os;
  os << "ply\nformat binary_little_endian 1.0\ncomment sar\nelement vertex " << pos.size()
     << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float "
        "nz\n";
  if (any_color) os << "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n";
  os << "element face " << idx.size() / 3 << "\nproperty list uchar uint vertex_indices\nend_header\n";
  static_assert(std::endian::native == std::endian::little, "the PLY writer writes the machine's byte order");
  std::string data = os.str();
  auto put = [&](const void* p, size_t n) { data.append(static_cast<const char*>(p), n); };
  for (size_t i = 0; i < pos.size(); ++i) {
    put(pos[i].data(), 12);
    put(nrm[i].data(), 12);
    if (any_color) put(rgba[i].data(), 4);
  }
  for (size_t i = 0; i + 2 < idx.size(); i += 3) {
    const uint8_t three = 3;
    put(&three, 1);
    put(&idx[i], 12);
  }
  WriteFileAtomically(path, data);
}

}  // namespace sar
