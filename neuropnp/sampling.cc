#include "neuropnp/sampling.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

namespace neuropose::neuropnp {

std::vector<uint8_t> SampleBernoulli(std::mt19937_64& rng, int n, double q) {
  std::vector<uint8_t> gates(static_cast<size_t>(n));
  for (auto& gate : gates) gate = Uniform01(rng) < q ? 1 : 0;
  return gates;
}

namespace {

// Gates of the m largest keys, ties to the lower index: the k-WTA circuit's outcome.
template <typename Key>
std::vector<uint8_t> LargestKeys(std::span<const Key> keys, int m) {
  std::vector<int> order(keys.size());
  std::iota(order.begin(), order.end(), 0);
  const auto before = [&](int a, int b) {
    const Key ka = keys[static_cast<size_t>(a)], kb = keys[static_cast<size_t>(b)];
    return ka != kb ? ka > kb : a < b;
  };
  std::nth_element(order.begin(), order.begin() + m, order.end(), before);
  std::vector<uint8_t> gates(keys.size(), 0);
  for (int k = 0; k < m; ++k) gates[static_cast<size_t>(order[static_cast<size_t>(k)])] = 1;
  return gates;
}

}  // namespace

std::vector<uint8_t> KWinners(std::span<const uint32_t> keys, int m) {
  return LargestKeys(keys, m);
}

std::vector<uint8_t> KWinnersWeighted(std::span<const uint32_t> draws,
                                      std::span<const double> weights, int m) {
  std::vector<double> keys(draws.size());
  for (size_t i = 0; i < draws.size(); ++i) {
    const double u = (static_cast<double>(draws[i]) + 0.5) * 0x1.0p-24;
    keys[i] = weights[i] > 0 ? std::log(weights[i]) - std::log(-std::log(u))
                             : -std::numeric_limits<double>::infinity();
  }
  return LargestKeys(std::span<const double>(keys), m);
}

std::vector<uint8_t> SampleExactly(std::mt19937_64& rng, int n, int m,
                                   std::span<const double> weights) {
  std::vector<uint32_t> draws(static_cast<size_t>(n));
  for (auto& draw : draws) draw = static_cast<uint32_t>(rng() >> (64 - kSampleKeyBits));
  return weights.empty() ? KWinners(draws, m) : KWinnersWeighted(draws, weights, m);
}

double CleanSampleLowerBound(std::span<const double> weights, std::span<const int> inliers, int m) {
  if (static_cast<int>(inliers.size()) < m) return 0;
  double total = 0;
  for (double w : weights) total += w;
  std::vector<double> inlier_weights;
  double inlier_total = 0;
  for (int i : inliers) {
    inlier_weights.push_back(weights[static_cast<size_t>(i)]);
    inlier_total += weights[static_cast<size_t>(i)];
  }
  std::sort(inlier_weights.begin(), inlier_weights.end(), std::greater<>());
  double p = 1, taken = 0;
  for (int j = 0; j < m; ++j) {
    const double left = total - taken;
    if (!(left > 0)) return 0;
    p *= std::max(0.0, inlier_total - taken) / left;
    taken += inlier_weights[static_cast<size_t>(j)];
  }
  return p;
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
