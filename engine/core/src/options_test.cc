#include "sar/core/options.h"

#include <gtest/gtest.h>

namespace sar {
namespace {

struct Inner {
  double radius_m = 0.01;
  static const OptionTable<Inner>& Table() {
    static const OptionTable<Inner> t = OptionTable<Inner>().Add("radius_m", &Inner::radius_m, Range::Above(0));
    return t;
  }
};

struct Outer {
  int points = 10, release = 2;
  double fraction = 0.5;
  bool fast = false;
  Inner inner;
  static const OptionTable<Outer>& Table() {
    static const OptionTable<Outer> t =
        OptionTable<Outer>()
            .Add("points", &Outer::points, Range::AtLeast(1))
            .Add("release", &Outer::release, Range::AtLeast(0))
            .Add("fraction", &Outer::fraction, Range::AboveUpTo(0, 1))
            .Add("fast", &Outer::fast)
            .Section("inner", &Outer::inner, Inner::Table())
            .AfterLoad([](const YamlNode& n, Outer* o) {
              if (!n.Has("release")) o->release = std::min(o->release, o->points);
            })
            .Rule([](const Outer& o) { return o.release <= o.points ? "" : "release must be at most points"; });
    return t;
  }
};

InputError LoadError(const std::string& text) {
  try {
    Outer::Table().Load(YamlNode::Parse(text, "o.yaml"));
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << text;
  return InputError({}, "");
}

TEST(Options, IsValidNamesTheFieldAndItsRange) {
  Outer o;
  std::string why;
  EXPECT_TRUE(Outer::Table().IsValid(o, &why));
  o.points = 0;
  EXPECT_FALSE(Outer::Table().IsValid(o, &why));
  EXPECT_EQ(why, "points must be at least 1 (got 0)");
  o.points = 10;
  o.fraction = 1.5;
  EXPECT_FALSE(Outer::Table().IsValid(o, &why));
  EXPECT_EQ(why, "fraction must be above 0 and at most 1 (got 1.5)");
  o.fraction = 0.5;
  o.inner.radius_m = 0;
  EXPECT_FALSE(Outer::Table().IsValid(o, &why));
  EXPECT_EQ(why, "inner.radius_m must be above 0 (got 0)");
  o.inner.radius_m = 0.01;
  o.release = 11;
  EXPECT_FALSE(Outer::Table().IsValid(o, &why));
  EXPECT_EQ(why, "release must be at most points");
  EXPECT_THROW(Outer::Table().Check(o), CheckError);
}

TEST(Options, LoadReadsEachKeyAndReportsTheLineAndKeyOfABadValue) {
  const Outer o = Outer::Table().Load(YamlNode::Parse("points: 1\nfast: true\ninner: {radius_m: 0.02}\n", "o.yaml"));
  EXPECT_EQ(o.points, 1);
  EXPECT_EQ(o.release, 1) << "lowered with points";
  EXPECT_TRUE(o.fast);
  EXPECT_DOUBLE_EQ(o.inner.radius_m, 0.02);
  EXPECT_DOUBLE_EQ(o.fraction, 0.5) << "untouched: the default";

  InputError e = LoadError("points: 3\nfraction: 0\n");
  EXPECT_EQ(e.where().line, 2);
  EXPECT_EQ(e.where().key, "fraction");
  EXPECT_EQ(e.message(), "fraction must be above 0 and at most 1 (got 0)");
  e = LoadError("inner:\n  radius_m: -1\n");
  EXPECT_EQ(e.where().line, 2);
  EXPECT_EQ(e.where().key, "inner.radius_m");
  e = LoadError("inner:\n  radus_m: 1\n");
  EXPECT_EQ(e.message(), "unknown key (did you mean 'radius_m'?)");
  e = LoadError("points: many\n");
  EXPECT_EQ(e.where().key, "points");
  e = LoadError("points: 3\nrelease: 5\n");
  EXPECT_EQ(e.message(), "release must be at most points");
}

TEST(Options, RangesDescribeThemselves) {
  EXPECT_EQ(Range::AtLeast(1).Describe(), "at least 1");
  EXPECT_EQ(Range::Above(0).Describe(), "above 0");
  EXPECT_EQ(Range::Between(100, 200000).Describe(), "between 100 and 200000");
  EXPECT_EQ(Range::Inside(0, 1).Describe(), "above 0 and below 1");
  EXPECT_EQ(Range::Any().Describe(), "any number");
  EXPECT_FALSE(Range::Any().Contains(std::numeric_limits<double>::quiet_NaN()));
}

}  // namespace
}  // namespace sar
