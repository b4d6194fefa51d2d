// SPDX-License-Identifier: Apache-2.0
// Order statistics shared by the daemon-side benchmarks (bench_daemon, bench_load,
// bench_status_load).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace labelpose::bench {

/// The p-quantile (0..1) of v, nearest rank rounded to the closest index; 0 for an empty v.
inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

}  // namespace labelpose::bench
