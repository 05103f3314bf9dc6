// The fuzz target's checks in the ordinary test suite: the corpus (every broken lesson and the
// demo lesson) and 20000 seeded mutations of it (byte flips, YAML punctuation inserted, cuts,
// repeated lines). Any broken invariant aborts (tests/fuzz/lesson_fuzz.h).
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "lesson_fuzz.h"
#include "sar/core/paths.h"
#include "test_support.h"

namespace sar::lesson {
namespace {

std::vector<std::string> Corpus() {
  std::vector<std::string> corpus;
  for (const auto& e : std::filesystem::directory_iterator(test::SourceDir() + "/tests/data/lessons/bad")) {
    if (e.path().extension() == ".yaml") corpus.push_back(ReadFile(e.path().string()));
  }
  corpus.push_back(ReadFile(test::SourceDir() + "/content/demo/lesson.yaml"));
  return corpus;
}

std::string Mutate(std::string s, std::mt19937& rng) {
  static const std::string kPunctuation = "{}[]:,-#&*!|>'\"%@\n\t ?.0123456789\\\x80\xff";
  const int ops = 1 + static_cast<int>(rng() % 4);
  for (int k = 0; k < ops && !s.empty(); ++k) {
    const size_t at = rng() % s.size();
    switch (rng() % 5) {
      case 0:
        s[at] = static_cast<char>(rng() % 256);
        break;
      case 1:
        s.insert(at, 1, kPunctuation[rng() % kPunctuation.size()]);
        break;
      case 2:
        s.erase(at, 1 + rng() % 16);
        break;
      case 3:
        s.resize(at);
        break;
      case 4: {  // repeat a line
        const size_t begin = s.rfind('\n', at), end = s.find('\n', at);
        const size_t b = begin == std::string::npos ? 0 : begin, e = end == std::string::npos ? s.size() : end;
        s.insert(e, s.substr(b, e - b));
        break;
      }
    }
  }
  return s;
}

TEST(LessonFuzzReplay, CorpusAndMutationsKeepTheParsersInvariants) {
  const std::vector<std::string> corpus = Corpus();
  ASSERT_GE(corpus.size(), 31u);
  for (const std::string& c : corpus) FuzzOneInput(c);
  std::mt19937 rng(20261213);
  for (int i = 0; i < 20000; ++i) FuzzOneInput(Mutate(corpus[rng() % corpus.size()], rng));
  // Inputs that have broken YAML parsers before: deep nesting, aliases, huge scalars.
  FuzzOneInput(std::string(5000, '[') + std::string(5000, ']'));
  FuzzOneInput("a: &x [*x]\n");
  FuzzOneInput("version: 1\nmeta: {title: " + std::string(1 << 20, 'x') +
               "}\nsteps: [{id: " + std::string(200000, 'a') + ", title: t}]\n");
  FuzzOneInput(std::string("\0\0\0", 3));
}

}  // namespace
}  // namespace sar::lesson
