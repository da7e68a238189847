// NeuroPnP's sampling layer: which correspondences a hypothesis is fitted to.
//   paper  each sampling neuron z_i fires with probability q (Bernoulli; |z| varies);
//   v2     a k-winners-take-all circuit: each z_i draws a noisy 24-bit key, and chi lowers a
//          shared threshold bit by bit (a binary search, one time step per key bit, counting
//          the z above it) until exactly m are above; those m open their gates. Uniform keys
//          give every m-subset the same chance, up to ties of the m-th key, which go to the
//          lower index (a chance below N m / 2^24 per draw).
#pragma once

#include <cstdint>
#include <random>
#include <span>
#include <vector>

namespace neuropose::neuropnp {

inline constexpr int kSampleKeyBits = 24;

// A uniform double in [0, 1) from the generator's 53 high bits: unlike
// std::uniform_real_distribution, the same on every standard library.
inline double Uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// The paper's layer: gates[i] = 1 with probability q, for i < n.
std::vector<uint8_t> SampleBernoulli(std::mt19937_64& rng, int n, double q);

// The v2 circuit on given keys (each < 2^kSampleKeyBits): gates of the m largest keys, ties to
// the lower index. 0 <= m <= keys.size().
std::vector<uint8_t> KWinners(std::span<const uint32_t> keys, int m);

// n uniform keys and KWinners on them.
std::vector<uint8_t> SampleExactly(std::mt19937_64& rng, int n, int m);

// The chance that an m-sample of the v2 circuit holds only inliers: C(I, m) / C(N, m).
double CleanSampleProbability(int correspondences, int inliers, int m);

}  // namespace neuropose::neuropnp
