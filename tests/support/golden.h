#pragma once
// Golden-image comparison shared by the rendering tests.
//
// Tolerance: Mesa llvmpipe is deterministic, so on this machine images match exactly; other
// drivers (a GPU's EGL) rasterise edges and filter textures slightly differently. A test allows a
// mean absolute difference of `max_mean` levels and at most `max_bad_fraction` of pixels off by
// more than 24 levels in any channel. On failure the actual and a diff image are written to the
// test output folder. SAR_UPDATE_GOLDEN=1 rewrites the golden file (look at it before committing).

#include <gtest/gtest.h>

#include <string>

#include "sar/assets/image.h"

namespace sar::test {

/// Compares with tests/golden/<name>.png; prints the figures.
::testing::AssertionResult MatchesGolden(const Image& actual,
                                         const std::string& name,
                                         double max_mean = 1.5,
                                         double max_bad_fraction = 0.005);

}  // namespace sar::test
