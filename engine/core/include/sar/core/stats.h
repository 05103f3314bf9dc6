#pragma once
// Summaries of measurements: the one place where percentiles and means are computed, for
// reports, figures and the tests' accuracy targets.

#include <cstddef>
#include <vector>

namespace sar {

/// The q-quantile (q in [0, 1]) by the nearest-rank rule: the sorted values' element at index
/// floor(q * n), clamped to the last; 0 for no values. Percentile(v, 0.5) is the median.
double Percentile(std::vector<double> values, double q);
/// The arithmetic mean; 0 for no values.
double Mean(const std::vector<double>& values);

struct Summary {
  size_t count = 0;
  double mean = 0, median = 0, p95 = 0, max = 0;
};
/// Count, mean, median, 95th percentile and maximum (Percentile's rule), in one sort.
Summary Summarise(std::vector<double> values);

}  // namespace sar
