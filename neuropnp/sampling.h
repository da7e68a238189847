// NeuroPnP's sampling layer: which correspondences a hypothesis is fitted to.
//   paper  each sampling neuron z_i fires with probability q (Bernoulli; |z| varies);
//   v2     a k-winners-take-all circuit: each z_i draws a noisy 24-bit key, and chi lowers a
//          shared threshold bit by bit (a binary search, one time step per key bit, counting
//          the z above it) until exactly m are above; those m open their gates. Uniform keys
//          give every m-subset the same chance, up to ties of the m-th key, which go to the
//          lower index (a chance below N m / 2^24 per draw). With a prior w per correspondence
//          (PnPProblem::weights) the key is log w_i plus Gumbel noise -log(-log u_i) of the
//          neuron's 24-bit draw u_i: the m largest are then m draws one after another without
//          replacement, each in proportion to w among those left (the Gumbel-top-k identity), and
//          a zero weight never wins. On a chip log w_i is a bias fixed with the problem and the
//          Gumbel transform of a 24-bit draw a lookup table, like the install's inverse square
//          root; the emulation computes both exactly.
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

// The weighted circuit on 24-bit draws (each < 2^kSampleKeyBits) and weights >= 0 (at least m
// positive): gates of the m largest keys log w_i - log(-log u_i), ties to the lower index.
std::vector<uint8_t> KWinnersWeighted(std::span<const uint32_t> draws,
                                      std::span<const double> weights, int m);

// n uniform draws and the circuit on them: KWinners, or KWinnersWeighted when `weights` is not
// empty.
std::vector<uint8_t> SampleExactly(std::mt19937_64& rng, int n, int m,
                                   std::span<const double> weights = {});

// The chance that an m-sample of the v2 circuit holds only inliers: C(I, m) / C(N, m).
double CleanSampleProbability(int correspondences, int inliers, int m);

// With weights: a lower bound on that chance for the inlier set `inliers`,
// prod_{j < m} (W_I - T_j) / (W - T_j), with W the total weight, W_I the inliers' and T_j the
// sum of their j largest weights (drawing the heaviest inliers first leaves the least inlier
// weight behind). Equal weights give C(I, m) / C(N, m) exactly.
double CleanSampleLowerBound(std::span<const double> weights, std::span<const int> inliers, int m);

}  // namespace neuropose::neuropnp
