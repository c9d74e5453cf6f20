#pragma once
// Polling helpers of the multi-process tests.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

namespace gaze::testing {

/// Polls pred() every poll until it holds or timeout passes; then one last
/// try. Returns whether it held.
template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout,
                std::chrono::milliseconds poll = std::chrono::milliseconds(5)) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(poll);
  }
  return pred();
}

/// max_i |v_i| over the first n values (0 for n <= 0).
inline double max_abs(const double* v, int n) {
  double m = 0;
  for (int i = 0; i < n; ++i) m = std::max(m, std::abs(v[i]));
  return m;
}

}  // namespace gaze::testing
