#include "backends/loihi2/fixed_point.h"

#include <algorithm>
#include <bit>
#include <cmath>

namespace neuropose::backends::loihi2 {
namespace {
__extension__ typedef __int128 Int128;
}  // namespace

QuantizedWeights QuantizeWeights(const std::vector<double>& values, int bits,
                                 OverflowCounts& counts) {
  QuantizedWeights out;
  double largest = 0;
  for (double v : values) largest = std::max(largest, std::fabs(v));
  const int64_t top = MaxMagnitude(bits);
  out.exponent = largest > 0 ? static_cast<int>(std::ceil(std::log2(largest / top))) : 0;
  out.mantissas.reserve(values.size());
  for (double v : values) {
    auto m = static_cast<int64_t>(std::lround(std::ldexp(v, -out.exponent)));
    if (m > top || m < -top - 1) {
      ++counts.weight_clips;
      m = std::clamp<int64_t>(m, -top - 1, top);
    }
    out.mantissas.push_back(static_cast<int32_t>(m));
  }
  return out;
}

double SlicedWeights::Value(size_t index) const {
  double value = 0;
  for (const QuantizedWeights& slice : slices) {
    value += std::ldexp(static_cast<double>(slice.mantissas[index]), slice.exponent);
  }
  return value;
}

SlicedWeights QuantizeWeightSlices(const std::vector<double>& values, int bits, int slices,
                                   OverflowCounts& counts) {
  SlicedWeights out;
  std::vector<double> residual = values;
  for (int k = 0; k < slices; ++k) {
    out.slices.push_back(QuantizeWeights(residual, bits, counts));
    const QuantizedWeights& q = out.slices.back();
    for (size_t i = 0; i < residual.size(); ++i) {
      residual[i] -= std::ldexp(static_cast<double>(q.mantissas[i]), q.exponent);
    }
  }
  return out;
}

double Multiplier::value() const { return std::ldexp(static_cast<double>(mantissa), -shift); }

Multiplier NormalizedMultiplier(double value, int bits) {
  Multiplier m;
  // value = f 2^e with f in [0.5, 1): mantissa = round(f 2^bits), shift = bits - e.
  int e = 0;
  const double f = std::frexp(value, &e);
  m.mantissa = std::llround(std::ldexp(f, bits));
  m.shift = bits - e;
  if (m.mantissa >= (int64_t{1} << bits)) {  // rounded up to 2^bits
    m.mantissa >>= 1;
    --m.shift;
  }
  return m;
}

int64_t Saturate(int64_t value, int bits, OverflowCounts& counts) {
  const int64_t top = MaxMagnitude(bits);
  if (value > top || value < -top) {
    ++counts.state_saturations;
    return std::clamp(value, -top, top);
  }
  return value;
}

int64_t Wrap(int64_t value, int bits, OverflowCounts& counts) {
  const int64_t top = MaxMagnitude(bits);
  if (value > top || value < -top - 1) {
    ++counts.accumulator_wraps;
    const uint64_t mask = (uint64_t{1} << bits) - 1;
    const uint64_t low = static_cast<uint64_t>(value) & mask;
    return low > static_cast<uint64_t>(top) ? static_cast<int64_t>(low) - (int64_t{1} << bits)
                                            : static_cast<int64_t>(low);
  }
  return value;
}

InverseSqrt::InverseSqrt(int table_entries, int newton_steps)
    : table_bits_(std::countr_zero(static_cast<unsigned>(table_entries))),
      newton_steps_(newton_steps) {
  // Entry k serves the m whose top table_bits bits equal k (m in [2^30, 2^32) uses the upper
  // three quarters); the host computes the table once, the chip only indexes it.
  table_.resize(static_cast<size_t>(table_entries));
  for (int k = 0; k < table_entries; ++k) {
    const double m = std::max(std::ldexp(k + 0.5, 32 - table_bits_), std::ldexp(1.0, 30));
    table_[static_cast<size_t>(k)] = static_cast<uint32_t>(std::ldexp(1.0, 46) / std::sqrt(m));
  }
}

int64_t InverseSqrt::operator()(uint64_t x, int result_bits) const {
  if (x == 0) return 0;
  // Normalize x = m * 4^e with m in [2^30, 2^32): an even shift keeps sqrt exact.
  int shift = std::countl_zero(x) - 32;  // bring the top bit to position 31 or 30
  if (shift % 2 != 0) --shift;
  const uint64_t m = shift >= 0 ? x << shift : x >> -shift;
  const int e = -shift / 2;  // x = m * 4^e  =>  1/sqrt(x) = 2^-e / sqrt(m)
  // y ~ 2^46 / sqrt(m) in [2^30, 2^31].
  int64_t y = table_[static_cast<size_t>(m >> (32 - table_bits_))];
  for (int step = 0; step < newton_steps_; ++step) {
    // With Y = y / 2^46 ~ 1/sqrt(m): Y' = Y (3 - m Y^2) / 2, in 2^30-scaled fixed point.
    const Int128 my2 = static_cast<Int128>(m) * y * y >> 62;  // m y^2 / 2^92, scaled 2^30
    y = static_cast<int64_t>(static_cast<Int128>(y) * ((int64_t{3} << 30) - my2) >> 31);
  }
  // 2^result_bits / sqrt(x) = y * 2^(result_bits - 46 - e).
  return ShiftBy(y, result_bits - 46 - e);
}

}  // namespace neuropose::backends::loihi2
