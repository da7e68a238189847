// SPose's 8-bit weights: the rule quantization-aware training applies and the loihi2 executor
// reproduces. Per layer, one power-of-two scale 2^e with e = ceil(log2 max|w|) - bits + 1
// (backends/loihi2/fixed_point.h's QuantizeWeights, Lava-optimization's rule) and mantissas
// round(w / 2^e) clipped to [-2^(bits-1), 2^(bits-1) - 1].
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

namespace neuropose::spose {

inline constexpr int kWeightBits = 8;

// e for a layer whose largest |weight| is max_abs (0 for an all-zero layer).
inline int WeightExponent(double max_abs, int bits = kWeightBits) {
  if (!(max_abs > 0)) return 0;
  return static_cast<int>(std::ceil(std::log2(max_abs))) - bits + 1;
}

// The values a layer's weights take after quantization, in place.
inline void QuantizeInPlace(std::vector<float>& weights, int bits = kWeightBits) {
  double max_abs = 0;
  for (const float w : weights) max_abs = std::max(max_abs, static_cast<double>(std::abs(w)));
  const double scale = std::ldexp(1.0, WeightExponent(max_abs, bits));
  const double lo = -std::ldexp(1.0, bits - 1), hi = std::ldexp(1.0, bits - 1) - 1;
  for (float& w : weights)
    w = static_cast<float>(std::clamp(std::nearbyint(w / scale), lo, hi) * scale);
}

}  // namespace neuropose::spose
