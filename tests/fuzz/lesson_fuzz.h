#pragma once
// One fuzz input through the lesson parser, with the invariants it must keep whatever the input:
// it never throws, every problem names the file, and a lesson without errors is consistent
// (steps exist, jumps and next lead to steps, buttons exist). A broken invariant aborts.

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "sar/lesson/lesson.h"

namespace sar::lesson {

inline void FuzzFail(const char* what) {
  std::fprintf(stderr, "lesson fuzz: invariant broken: %s\n", what);
  std::abort();
}

inline void FuzzOneInput(const std::string& text) {
  // Assets resolve against the broken-lesson corpus folder, which has a few real files.
  static const std::string path = std::string(SAR_FUZZ_LESSON_DIR) + "/fuzz_input.yaml";
  std::vector<Problem> problems;
  Lesson l;
  try {
    l = ParseLesson(text, path, &problems);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lesson fuzz: ParseLesson threw: %s\n", e.what());
    FuzzFail("ParseLesson threw");
  } catch (...) {
    FuzzFail("ParseLesson threw");
  }
  for (const Problem& p : problems) {
    if (p.where.file != path) FuzzFail("a problem without the file name");
    if (p.message.empty()) FuzzFail("a problem without a message");
  }
  if (HasErrors(problems)) return;
  if (l.steps.empty()) FuzzFail("an error-free lesson without steps");
  for (const Step& s : l.steps) {
    if (!s.next.empty() && l.StepIndex(s.next) < 0) FuzzFail("next leads nowhere");
    for (const auto& [button, target] : s.jumps) {
      if (l.StepIndex(target) < 0 || !l.FindButton(button)) FuzzFail("a jump leads nowhere");
    }
    for (const std::string& b : s.buttons) {
      if (!l.FindButton(b)) FuzzFail("a step shows a button that does not exist");
    }
  }
}

}  // namespace sar::lesson
