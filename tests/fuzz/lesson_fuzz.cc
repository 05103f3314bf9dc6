// Fuzz target for the lesson parser (libFuzzer). Build and run it with the fuzz preset
// (docs/lessons.md, "Fuzzing"):
//   cmake --preset fuzz && cmake --build --preset fuzz --target lesson_fuzz
//   build/fuzz/tests/lesson_fuzz -max_total_time=600 tests/data/lessons/bad content/demo
// tests/fuzz/lesson_fuzz_replay.cc runs the same checks over the corpus and mutations of it in
// the ordinary test suite.
#include "lesson_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  sar::lesson::FuzzOneInput(std::string(reinterpret_cast<const char*>(data), size));
  return 0;
}
