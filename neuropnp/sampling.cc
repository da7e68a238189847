#include "neuropnp/sampling.h"

#include <algorithm>
#include <numeric>

namespace neuropose::neuropnp {

std::vector<uint8_t> SampleBernoulli(std::mt19937_64& rng, int n, double q) {
  std::vector<uint8_t> gates(static_cast<size_t>(n));
  for (auto& gate : gates) gate = Uniform01(rng) < q ? 1 : 0;
  return gates;
}

std::vector<uint8_t> KWinners(std::span<const uint32_t> keys, int m) {
  std::vector<int> order(keys.size());
  std::iota(order.begin(), order.end(), 0);
  const auto before = [&](int a, int b) {
    return keys[static_cast<size_t>(a)] != keys[static_cast<size_t>(b)]
               ? keys[static_cast<size_t>(a)] > keys[static_cast<size_t>(b)]
               : a < b;
  };
  std::nth_element(order.begin(), order.begin() + m, order.end(), before);
  std::vector<uint8_t> gates(keys.size(), 0);
  for (int k = 0; k < m; ++k) gates[static_cast<size_t>(order[static_cast<size_t>(k)])] = 1;
  return gates;
}

std::vector<uint8_t> SampleExactly(std::mt19937_64& rng, int n, int m) {
  std::vector<uint32_t> keys(static_cast<size_t>(n));
  for (auto& key : keys) key = static_cast<uint32_t>(rng() >> (64 - kSampleKeyBits));
  return KWinners(keys, m);
}

double CleanSampleProbability(int correspondences, int inliers, int m) {
  if (inliers < m) return 0;
  // prod_{k < m} (I - k) / (N - k), without the factorials.
  double p = 1;
  for (int k = 0; k < m; ++k) {
    p *= static_cast<double>(inliers - k) / static_cast<double>(correspondences - k);
  }
  return p;
}

}  // namespace neuropose::neuropnp
