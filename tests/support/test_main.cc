// gtest main for every test binary. Random generators in tests are seeded explicitly; this main
// only fixes the shuffle seed so a run is reproducible.
#include <gtest/gtest.h>

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::GTEST_FLAG(random_seed) = 1;
  return RUN_ALL_TESTS();
}
