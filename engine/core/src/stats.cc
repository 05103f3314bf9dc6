#include "sar/core/stats.h"

#include <algorithm>
#include <cmath>

namespace sar {
namespace {

// Index of the q-quantile in n sorted values. The small epsilon keeps q * n that is a whole
// number in exact arithmetic (0.95 * 20) from landing one below it in floating point.
size_t QuantileIndex(size_t n, double q) {
  const double x = std::floor(std::clamp(q, 0.0, 1.0) * static_cast<double>(n) + 1e-9);
  return std::min(n - 1, static_cast<size_t>(x));
}

}  // namespace

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0;
  const size_t i = QuantileIndex(values.size(), q);
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(i), values.end());
  return values[i];
}

double Mean(const std::vector<double>& values) {
  if (values.empty()) return 0;
  double sum = 0;
  for (double v : values) sum += v;
  return sum / static_cast<double>(values.size());
}

Summary Summarise(std::vector<double> values) {
  Summary s;
  s.count = values.size();
  if (values.empty()) return s;
  s.mean = Mean(values);
  std::sort(values.begin(), values.end());
  s.median = values[QuantileIndex(values.size(), 0.5)];
  s.p95 = values[QuantileIndex(values.size(), 0.95)];
  s.max = values.back();
  return s;
}

}  // namespace sar
