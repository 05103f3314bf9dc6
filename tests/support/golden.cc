#include "golden.h"

#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "test_support.h"

namespace sar::test {

::testing::AssertionResult MatchesGolden(const Image& actual,
                                         const std::string& name,
                                         double max_mean,
                                         double max_bad_fraction) {
  const std::string golden_path = SourceDir() + "/tests/golden/" + name + ".png";
  if (std::getenv("SAR_UPDATE_GOLDEN")) {
    SavePng(golden_path, actual);
    std::cout << "[ golden   ] rewrote " << golden_path << "\n";
    return ::testing::AssertionSuccess();
  }
  if (!std::filesystem::exists(golden_path)) {
    return ::testing::AssertionFailure() << golden_path << " missing; run with SAR_UPDATE_GOLDEN=1";
  }
  const Image golden = LoadImage(golden_path);
  if (golden.width != actual.width || golden.height != actual.height) {
    SavePng(OutputDir() + "/" + name + ".actual.png", actual);
    return ::testing::AssertionFailure() << "size " << actual.width << "x" << actual.height << ", golden "
                                         << golden.width << "x" << golden.height;
  }
  Image diff(actual.width, actual.height);
  double sum = 0;
  size_t bad = 0;
  for (size_t i = 0; i < actual.rgba.size(); i += 4) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) {
      const int d = std::abs(actual.rgba[i + c] - golden.rgba[i + c]);
      sum += d;
      worst = std::max(worst, d);
      diff.rgba[i + c] = static_cast<uint8_t>(std::min(255, d * 8));
    }
    diff.rgba[i + 3] = 255;
    bad += worst > 24;
  }
  const double pixels = static_cast<double>(actual.width) * actual.height;
  const double mean = sum / (pixels * 3), bad_fraction = static_cast<double>(bad) / pixels;
  std::cout << "[ figures  ] golden " << name << ": mean |diff| " << mean
            << ", pixels off by > 24: " << 100 * bad_fraction << " %\n";
  if (mean <= max_mean && bad_fraction <= max_bad_fraction) return ::testing::AssertionSuccess();
  SavePng(OutputDir() + "/" + name + ".actual.png", actual);
  SavePng(OutputDir() + "/" + name + ".diff.png", diff);
  return ::testing::AssertionFailure() << "golden " << name << " mismatch (mean " << mean << ", bad "
                                       << 100 * bad_fraction << " %); actual and diff written to " << OutputDir();
}

}  // namespace sar::test
