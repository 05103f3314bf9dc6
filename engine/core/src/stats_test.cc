#include "sar/core/stats.h"

#include <gtest/gtest.h>

namespace sar {
namespace {

TEST(Stats, NearestRankPercentilesMeanAndSummary) {
  std::vector<double> v;
  for (int i = 20; i >= 1; --i) v.push_back(i);  // 20 .. 1, unsorted
  EXPECT_EQ(Percentile(v, 0.5), 11);             // index 10 of 1..20
  EXPECT_EQ(Percentile(v, 0.95), 20);            // 0.95 * 20 = 19 exactly, not 18.999...
  EXPECT_EQ(Percentile(v, 0.0), 1);
  EXPECT_EQ(Percentile(v, 1.0), 20);
  EXPECT_DOUBLE_EQ(Mean(v), 10.5);
  const Summary s = Summarise(v);
  EXPECT_EQ(s.count, 20u);
  EXPECT_EQ(s.median, 11);
  EXPECT_EQ(s.p95, 20);
  EXPECT_EQ(s.max, 20);
  EXPECT_DOUBLE_EQ(s.mean, 10.5);
  EXPECT_EQ(Percentile({}, 0.5), 0);
  EXPECT_EQ(Mean({}), 0);
  EXPECT_EQ(Summarise({}).count, 0u);
}

}  // namespace
}  // namespace sar
