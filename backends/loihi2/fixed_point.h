// Integer arithmetic of a Loihi-style datapath: shared-exponent weight quantization, state
// saturation, accumulator wrap-around, and an inverse square root without division. Every
// operation that clips or wraps counts it, so a solve can report how often it happened.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace neuropose::backends::loihi2 {

// How often the datapath clipped or wrapped during a solve.
struct OverflowCounts {
  int64_t state_saturations = 0;  // a neuron state clipped to +-(2^(bits-1) - 1)
  int64_t accumulator_wraps = 0;  // a dendritic sum wrapped at the accumulator width
  int64_t weight_clips = 0;       // a weight rounded outside the mantissa range (quantization)
  OverflowCounts& operator+=(const OverflowCounts& o) {
    state_saturations += o.state_saturations;
    accumulator_wraps += o.accumulator_wraps;
    weight_clips += o.weight_clips;
    return *this;
  }
  int64_t total() const { return state_saturations + accumulator_wraps + weight_clips; }
};

// Real weights as integer mantissas sharing one exponent: value ~ mantissa * 2^exponent, with
// mantissas in [-2^(bits-1), 2^(bits-1) - 1]. The exponent is the smallest that represents the
// largest |value| (Lava-optimization's rule, exp = ceil(log2 max|W|) - bits + 1).
struct QuantizedWeights {
  std::vector<int32_t> mantissas;
  int exponent = 0;
};
QuantizedWeights QuantizeWeights(const std::vector<double>& values, int bits,
                                 OverflowCounts& counts);

// A real weight group carried by several parallel synapse groups (DatapathProfile::
// weight_slices): slice 0 is QuantizeWeights(values), slice k quantizes what slices 0..k-1 left
// over, with its own exponent. The dendrite sums the slices' contributions, each shifted by its
// own exponent.
struct SlicedWeights {
  std::vector<QuantizedWeights> slices;
  size_t size() const { return slices.empty() ? 0 : slices.front().mantissas.size(); }
  // The real value the slices represent (for tests and diagnostics).
  double Value(size_t index) const;
};
SlicedWeights QuantizeWeightSlices(const std::vector<double>& values, int bits, int slices,
                                   OverflowCounts& counts);

// A real multiplier of a neuron program as mantissa * 2^-shift, rounded to nearest, with the
// mantissa in [2^(bits-1), 2^bits) (value > 0, bits >= 1).
struct Multiplier {
  int64_t mantissa = 0;
  int shift = 0;
  double value() const;
};
Multiplier NormalizedMultiplier(double value, int bits);

// The largest magnitude a signed `bits`-bit state holds.
inline int64_t MaxMagnitude(int bits) { return (int64_t{1} << (bits - 1)) - 1; }

// Clips to +-MaxMagnitude(bits), counting a clip.
int64_t Saturate(int64_t value, int bits, OverflowCounts& counts);

// Two's-complement wrap to `bits`, counting a wrap.
int64_t Wrap(int64_t value, int bits, OverflowCounts& counts);

// value * 2^shift: a left shift for shift >= 0, otherwise an arithmetic right shift after
// adding half an LSB, i.e. rounding to nearest. The hardware shifter floors; the extra add
// (one instruction of the neuron program) removes the -1/2 LSB bias that a floor adds on every
// step, which the gradient dynamics would otherwise integrate into an offset of ~1/alpha LSB
// along the DLT direction.
// Shifts past the word stay defined (a weight quantized from an extreme input can carry an
// exponent of -100): a right shift by 64 or more rounds every int64 to 0, and a left
// shift that overflows saturates at the int64 limits, which Saturate then clips to the state.
inline int64_t ShiftBy(int64_t value, int shift) {
  if (shift >= 0) {
    if (value == 0) return 0;
    const int64_t limit = shift >= 63 ? 0 : INT64_MAX >> shift;
    if (value > limit) return INT64_MAX;
    if (value < -limit) return INT64_MIN;
    return value * (int64_t{1} << shift);
  }
  if (shift < -63) return 0;  // |value / 2^64| <= 1/2
  if (shift == -63) return value < -(int64_t{1} << 62) ? -1 : 0;
  const int64_t half = int64_t{1} << (-shift - 1);
  if (value > INT64_MAX - half) return (value >> -shift) + 1;
  return (value + half) >> -shift;
}

// a + b, held at the int64 limits: the slices' shifted sums of a saturated ShiftBy must not wrap
// (Saturate then clips the result to the state's bits).
inline int64_t SaturatingAdd(int64_t a, int64_t b) {
  int64_t sum;
  if (__builtin_add_overflow(a, b, &sum)) return b > 0 ? INT64_MAX : INT64_MIN;
  return sum;
}

// The dendritic input of a sliced weight group: sum over slices of (sum_j m[offset + j] x[j])
// shifted by (slice exponent + shift), each slice's sum rounded once.
template <typename X>
int64_t SlicedDot(const SlicedWeights& w, size_t offset, const X& x, size_t count, int shift) {
  int64_t total = 0;
  for (const QuantizedWeights& slice : w.slices) {
    int64_t sum = 0;
    for (size_t j = 0; j < count; ++j) sum += slice.mantissas[offset + j] * x[j];
    total = SaturatingAdd(total, ShiftBy(sum, slice.exponent + shift));
  }
  return total;
}

// One weight of a sliced group times x.
inline int64_t SlicedProduct(const SlicedWeights& w, size_t index, int64_t x, int shift) {
  int64_t total = 0;
  for (const QuantizedWeights& slice : w.slices) {
    total = SaturatingAdd(total, ShiftBy(slice.mantissas[index] * x, slice.exponent + shift));
  }
  return total;
}

// 2^result_bits / sqrt(x) for x > 0 (result_bits <= 46), without division: the leading-zero count
// normalizes x to [2^30, 2^32), a host-built table of `table_entries` gives a first guess, and
// Newton steps y <- y (3 - x y^2) / 2 (multiplies and shifts only) refine it.
class InverseSqrt {
 public:
  InverseSqrt(int table_entries, int newton_steps);
  int64_t operator()(uint64_t x, int result_bits) const;

 private:
  std::vector<uint32_t> table_;  // 2^31 / sqrt(m) for m at the centre of each table bucket
  int table_bits_;
  int newton_steps_;
};

}  // namespace neuropose::backends::loihi2
