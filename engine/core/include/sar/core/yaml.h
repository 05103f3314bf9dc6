#pragma once
// Reading YAML files that people edit, with errors that name file, line, column and key.
// Every file has a `version` field; readers check it with YamlNode::CheckVersion.

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sar/core/error.h"
#include "sar/core/pose.h"

namespace sar {

/// The closest of `candidates` to `word` within two edits (a typo), or "" when none is that close.
std::string ClosestMatch(const std::string& word, const std::vector<std::string>& candidates);
/// "unknown <what> 'word' (did you mean 'x'?)" when a candidate is close, else
/// "unknown <what> 'word' (choose a, b or c)": the message for a misspelt value.
std::string UnknownValueMessage(const std::string& what,
                                const std::string& word,
                                const std::vector<std::string>& candidates);

class YamlNode {
 public:
  YamlNode(std::shared_ptr<const std::string> file, YAML::Node node, std::string key_path);

  /// Loads and parses a file; a missing file or a syntax error is an InputError.
  static YamlNode LoadFile(const std::string& path);
  /// Parses text; `name` stands for the file in messages.
  static YamlNode Parse(const std::string& text, const std::string& name);

  const std::string& file() const { return *file_; }
  const std::string& key_path() const { return key_path_; }
  SourceLocation Location() const;
  [[noreturn]] void Fail(const std::string& message) const;

  bool IsMap() const { return node_.IsMap(); }
  bool IsSequence() const { return node_.IsSequence(); }
  bool Has(const std::string& key) const;
  /// A required key of a map: missing is an error naming the key.
  YamlNode operator[](const std::string& key) const;
  std::optional<YamlNode> Find(const std::string& key) const;
  /// Elements of a sequence (an error if this is not one).
  std::vector<YamlNode> Items() const;
  /// Keys of a map in file order (an error if this is not one).
  std::vector<std::string> Keys() const;
  /// An error naming the first key that is not in `allowed` (and the closest allowed one).
  void CheckKeys(std::initializer_list<const char*> allowed) const;
  void CheckKeys(const std::vector<std::string>& allowed) const;
  /// Requires `version` to be present and equal to `supported`.
  void CheckVersion(int supported) const;

  std::string AsString() const;
  /// A word that must be one of `choices`; otherwise an error that suggests the closest one:
  /// `unknown action 'previus' (did you mean 'previous'?)`. `what` names the kind of value.
  std::string AsChoice(const std::string& what, const std::vector<std::string>& choices) const;
  double AsDouble() const;
  int AsInt() const;
  bool AsBool() const;
  /// A sequence of exactly n numbers.
  std::vector<double> AsDoubles(size_t n) const;
  Eigen::Vector3d AsVector3() const { return AsFixed<3>(); }

  template <class T>
  T Get(const std::string& key, const T& fallback) const;

 private:
  template <int N>
  Eigen::Matrix<double, N, 1> AsFixed() const {
    const std::vector<double> v = AsDoubles(N);
    return Eigen::Map<const Eigen::Matrix<double, N, 1>>(v.data());
  }

  std::string KeyOf(const YAML::Node& key) const;

  std::shared_ptr<const std::string> file_;
  YAML::Node node_;
  std::string key_path_;
};

/// A pose in a YAML file:  { translation: [x, y, z], rotation_deg: [rx, ry, rz] }  (fixed axes
/// x, y, z; metres and degrees) or  { translation: [...], quaternion_wxyz: [w, x, y, z] }.
/// Both keys are optional (identity).
Pose ParsePose(const YamlNode& node);

template <>
inline double YamlNode::Get<double>(const std::string& key, const double& fallback) const {
  auto n = Find(key);
  return n ? n->AsDouble() : fallback;
}
template <>
inline int YamlNode::Get<int>(const std::string& key, const int& fallback) const {
  auto n = Find(key);
  return n ? n->AsInt() : fallback;
}
template <>
inline bool YamlNode::Get<bool>(const std::string& key, const bool& fallback) const {
  auto n = Find(key);
  return n ? n->AsBool() : fallback;
}
template <>
inline std::string YamlNode::Get<std::string>(const std::string& key, const std::string& fallback) const {
  auto n = Find(key);
  return n ? n->AsString() : fallback;
}

}  // namespace sar
