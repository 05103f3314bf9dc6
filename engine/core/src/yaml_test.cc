#include "sar/core/yaml.h"

#include <gtest/gtest.h>

namespace sar {
namespace {

// Runs f, expects an InputError, returns it.
template <class F>
InputError ExpectInputError(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError thrown";
  return InputError({}, "");
}

TEST(Yaml, SyntaxErrorNamesFileAndLine) {
  const auto e = ExpectInputError([] { YamlNode::Parse("version: 1\nobjects: [1, 2\n", "s.yaml"); });
  EXPECT_EQ(e.where().file, "s.yaml");
  EXPECT_GE(e.where().line, 2);
  EXPECT_NE(std::string(e.what()).find("syntax"), std::string::npos);
}

TEST(Yaml, MissingKeyUnknownKeyAndWrongType) {
  const YamlNode root = YamlNode::Parse("version: 1\nobjects:\n  - mesh: a.glb\n    colour: [1, 0, 0]\n", "s.yaml");
  const YamlNode obj = root["objects"].Items().at(0);
  auto e = ExpectInputError([&] { obj.CheckKeys({"mesh", "color"}); });
  EXPECT_EQ(e.where().line, 4);
  EXPECT_EQ(e.where().column, 5);
  EXPECT_EQ(e.where().key, "objects[0].colour");
  EXPECT_NE(std::string(e.what()).find("did you mean 'color'"), std::string::npos);

  e = ExpectInputError([&] { obj["pose"]; });
  EXPECT_EQ(e.where().key, "objects[0].pose");
  EXPECT_EQ(e.where().line, 3);

  e = ExpectInputError([&] { obj["mesh"].AsDouble(); });
  EXPECT_EQ(e.where().key, "objects[0].mesh");
  EXPECT_EQ(e.where().line, 3);

  e = ExpectInputError([&] { obj["colour"].AsDoubles(4); });
  EXPECT_NE(std::string(e.what()).find("list of 4 numbers"), std::string::npos);
}

TEST(Yaml, VersionChecked) {
  EXPECT_NO_THROW(YamlNode::Parse("version: 1\n", "v.yaml").CheckVersion(1));
  const auto e = ExpectInputError([] { YamlNode::Parse("version: 3\n", "v.yaml").CheckVersion(1); });
  EXPECT_EQ(e.where().key, "version");
  ExpectInputError([] { YamlNode::Parse("title: x\n", "v.yaml").CheckVersion(1); });
}

// Found by the lesson fuzzer: YAML allows lists and maps as keys; they are input errors here,
// not yaml-cpp exceptions escaping.
TEST(Yaml, KeysThatAreNotWordsAreInputErrors) {
  const YamlNode n = YamlNode::Parse("{[a, b]: 1, c: 2}\n", "k.yaml");
  const auto e = ExpectInputError([&] { n.CheckKeys({"c"}); });
  EXPECT_NE(e.message().find("plain word"), std::string::npos);
  ExpectInputError([&] { n.Keys(); });
  EXPECT_EQ(YamlNode::Parse("x: 1\ny: 2\n", "k.yaml").Keys(), (std::vector<std::string>{"x", "y"}));
}

TEST(Yaml, PoseParsing) {
  const YamlNode n = YamlNode::Parse("translation: [0.1, 0.2, 0.3]\nrotation_deg: [0, 0, 90]\n", "p.yaml");
  const Pose p = ParsePose(n);
  EXPECT_LT((p * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(0.1, 1.2, 0.3)).norm(), 1e-12);
  const YamlNode q = YamlNode::Parse("quaternion_wxyz: [0, 0, 0, 0]\n", "p.yaml");
  ExpectInputError([&] { ParsePose(q); });
  ExpectInputError([] { YamlNode::Parse("translation: [1, nan, 0]\n", "p.yaml")["translation"].AsVector3(); });
}

TEST(Yaml, MisspeltValuesGetTheClosestChoiceOrTheList) {
  const YamlNode n = YamlNode::Parse("action: previus\nother: sideways\nok: next\n", "v.yaml");
  const std::vector<std::string> actions = {"first", "previous", "next", "last"};
  try {
    n["action"].AsChoice("action", actions);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.message(), "unknown action 'previus' (did you mean 'previous'?)");
    EXPECT_EQ(e.where().line, 1);
    EXPECT_EQ(e.where().key, "action");
  }
  try {
    n["other"].AsChoice("action", actions);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.message(), "unknown action 'sideways' (choose first, previous, next or last)");
  }
  EXPECT_EQ(n["ok"].AsChoice("action", actions), "next");
  EXPECT_EQ(ClosestMatch("openni", {"sim", "openni2", "replay"}), "openni2");
  EXPECT_EQ(ClosestMatch("kinect", {"sim", "openni2", "replay"}), "");
}

}  // namespace
}  // namespace sar
