#include "sar/core/yaml.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace sar {
namespace {

// Levenshtein distance, to suggest the intended key for a misspelt one.
size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

}  // namespace

YamlNode::YamlNode(std::shared_ptr<const std::string> file, YAML::Node node, std::string key_path)
    : file_(std::move(file)), node_(node), key_path_(std::move(key_path)) {}

YamlNode YamlNode::LoadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0, ""}, "cannot open file (does it exist, is it readable?)");
  std::stringstream ss;
  ss << in.rdbuf();
  return Parse(ss.str(), path);
}

YamlNode YamlNode::Parse(const std::string& text, const std::string& name) {
  auto file = std::make_shared<const std::string>(name);
  try {
    YAML::Node root = YAML::Load(text);
    if (!root.IsDefined() || root.IsNull()) {
      throw InputError({name, 1, 1, ""}, "the file is empty");
    }
    return {file, root, ""};
  } catch (const YAML::Exception& e) {
    throw InputError({name, e.mark.line + 1, e.mark.column + 1, ""}, "YAML syntax error: " + e.msg);
  }
}

SourceLocation YamlNode::Location() const {
  const YAML::Mark m = node_.Mark();
  const bool known = m.line >= 0 && !m.is_null();
  return {*file_, known ? m.line + 1 : 0, known ? m.column + 1 : 0, key_path_};
}

void YamlNode::Fail(const std::string& message) const { throw InputError(Location(), message); }

bool YamlNode::Has(const std::string& key) const { return node_.IsMap() && node_[key]; }

std::optional<YamlNode> YamlNode::Find(const std::string& key) const {
  if (!node_.IsMap()) Fail("expected a map (key: value pairs)");
  YAML::Node child = node_[key];
  if (!child) return std::nullopt;
  return YamlNode(file_, child, key_path_.empty() ? key : key_path_ + "." + key);
}

YamlNode YamlNode::operator[](const std::string& key) const {
  auto child = Find(key);
  if (!child) {
    SourceLocation where = Location();
    where.key = key_path_.empty() ? key : key_path_ + "." + key;
    throw InputError(where, "required key is missing");
  }
  return *child;
}

std::vector<YamlNode> YamlNode::Items() const {
  if (!node_.IsSequence()) Fail("expected a list");
  std::vector<YamlNode> items;
  for (size_t i = 0; i < node_.size(); ++i) {
    items.emplace_back(file_, node_[i], key_path_ + "[" + std::to_string(i) + "]");
  }
  return items;
}

std::string YamlNode::KeyOf(const YAML::Node& key) const {
  // `{[a, b]: 1}` and `? {a: 1}` are valid YAML with keys that are not text.
  if (!key.IsScalar()) YamlNode(file_, key, key_path_).Fail("a key must be a plain word, not a list or a map");
  return key.Scalar();
}

std::vector<std::string> YamlNode::Keys() const {
  if (!node_.IsMap()) Fail("expected a map (key: value pairs)");
  std::vector<std::string> keys;
  for (const auto& kv : node_) keys.push_back(KeyOf(kv.first));
  return keys;
}

std::string ClosestMatch(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = 3;  // suggest only close matches
  for (const std::string& c : candidates) {
    const size_t d = EditDistance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  return best;
}

std::string UnknownValueMessage(const std::string& what,
                                const std::string& word,
                                const std::vector<std::string>& candidates) {
  std::string msg = "unknown " + what + " '" + word + "'";
  const std::string best = ClosestMatch(word, candidates);
  if (!best.empty()) return msg + " (did you mean '" + best + "'?)";
  msg += " (choose ";
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (i) msg += i + 1 == candidates.size() ? " or " : ", ";
    msg += candidates[i];
  }
  return msg + ")";
}

std::string YamlNode::AsChoice(const std::string& what, const std::vector<std::string>& choices) const {
  const std::string v = AsString();
  if (std::find(choices.begin(), choices.end(), v) == choices.end()) Fail(UnknownValueMessage(what, v, choices));
  return v;
}

void YamlNode::CheckKeys(std::initializer_list<const char*> allowed) const {
  CheckKeys(std::vector<std::string>(allowed.begin(), allowed.end()));
}

void YamlNode::CheckKeys(const std::vector<std::string>& allowed) const {
  if (!node_.IsMap()) Fail("expected a map (key: value pairs)");
  for (const auto& kv : node_) {
    const std::string key = KeyOf(kv.first);
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    const std::string best = ClosestMatch(key, allowed);
    std::string msg = "unknown key";
    if (!best.empty()) msg += " (did you mean '" + best + "'?)";
    const YAML::Mark m = kv.first.Mark();
    throw InputError({*file_, m.line + 1, m.column + 1, key_path_.empty() ? key : key_path_ + "." + key}, msg);
  }
}

void YamlNode::CheckVersion(int supported) const {
  const int v = (*this)["version"].AsInt();
  if (v != supported) {
    Find("version")->Fail("unsupported version " + std::to_string(v) + " (this build reads version " +
                          std::to_string(supported) + ")");
  }
}

std::string YamlNode::AsString() const {
  if (!node_.IsScalar()) Fail("expected a text value");
  return node_.Scalar();
}

double YamlNode::AsDouble() const {
  if (!node_.IsScalar()) Fail("expected a number");
  double v = 0;
  if (!YAML::convert<double>::decode(node_, v)) Fail("expected a number, got '" + node_.Scalar() + "'");
  if (!std::isfinite(v)) Fail("expected a finite number, got '" + node_.Scalar() + "'");
  return v;
}

int YamlNode::AsInt() const {
  if (!node_.IsScalar()) Fail("expected a whole number");
  int v = 0;
  if (!YAML::convert<int>::decode(node_, v)) {
    Fail("expected a whole number, got '" + node_.Scalar() + "'");
  }
  return v;
}

bool YamlNode::AsBool() const {
  bool v = false;
  if (!node_.IsScalar() || !YAML::convert<bool>::decode(node_, v)) Fail("expected true or false");
  return v;
}

std::vector<double> YamlNode::AsDoubles(size_t n) const {
  if (!node_.IsSequence() || node_.size() != n) {
    Fail("expected a list of " + std::to_string(n) + " numbers");
  }
  std::vector<double> v;
  for (const YamlNode& item : Items()) v.push_back(item.AsDouble());
  return v;
}

Pose ParsePose(const YamlNode& node) {
  node.CheckKeys({"translation", "rotation_deg", "quaternion_wxyz"});
  const Eigen::Vector3d t = node.Has("translation") ? node["translation"].AsVector3() : Eigen::Vector3d::Zero();
  if (node.Has("rotation_deg") && node.Has("quaternion_wxyz")) {
    node["quaternion_wxyz"].Fail("give either rotation_deg or quaternion_wxyz, not both");
  }
  if (node.Has("quaternion_wxyz")) {
    const auto q = node["quaternion_wxyz"].AsDoubles(4);
    Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    if (quat.norm() < 1e-9) node["quaternion_wxyz"].Fail("quaternion has zero length");
    return {quat.normalized(), t};
  }
  if (node.Has("rotation_deg")) {
    const Eigen::Vector3d r = node["rotation_deg"].AsVector3() * (M_PI / 180.0);
    return Pose::FromEulerXyz(r.x(), r.y(), r.z(), t);
  }
  return {Eigen::Quaterniond::Identity(), t};
}

}  // namespace sar
