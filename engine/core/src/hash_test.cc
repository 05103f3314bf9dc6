// The fingerprint against FNV-1a's published 64-bit test vectors, and over a file.
#include "sar/core/hash.h"

#include <gtest/gtest.h>

#include <fstream>

#include "sar/core/error.h"
#include "test_support.h"

namespace sar {
namespace {

TEST(Fnv1a, MatchesThePublishedVectors) {
  EXPECT_EQ(Fnv1a().Hex(), "cbf29ce484222325");
  EXPECT_EQ(Fnv1a().Add("a").Hex(), "af63dc4c8601ec8c");
  EXPECT_EQ(Fnv1a().Add("foobar").Hex(), "85944171f73967e8");
  EXPECT_EQ(Fnv1a().Add("foo").Add("bar").value(), Fnv1a().Add("foobar").value());
}

TEST(Fnv1a, AFileHashesAsItsBytesAndAMissingOneIsAnInputError) {
  const std::string path = test::OutputDir() + "/hash_test.bin";
  std::string bytes(200000, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7 % 251);
  std::ofstream(path, std::ios::binary) << bytes;
  EXPECT_EQ(Fnv1a().AddFile(path).value(), Fnv1a().Add(bytes).value());
  EXPECT_THROW(Fnv1a().AddFile(path + ".missing"), InputError);
}

}  // namespace
}  // namespace sar
