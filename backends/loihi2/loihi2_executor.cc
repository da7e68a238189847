#include "backends/loihi2/loihi2_executor.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "geometry/normalization.h"
#include "neuropnp/sampling.h"

namespace neuropose::backends::loihi2 {
namespace {

// The largest coordinate of the points that are not gross outliers (geometry/normalization.h).
template <int Dim>
double CoordinateBound(const std::vector<Eigen::Matrix<double, Dim, 1>>& points) {
  double bound = 0;
  for (const auto& x : geometry::WithoutGrossOutliers<Dim>(points)) {
    bound = std::max(bound, x.cwiseAbs().maxCoeff());
  }
  return bound;
}

template <int Dim>
Eigen::Matrix<double, Dim, 1> ClipCoordinates(const Eigen::Matrix<double, Dim, 1>& x, double bound,
                                              OverflowCounts& counts) {
  Eigen::Matrix<double, Dim, 1> clipped = x;
  for (int d = 0; d < Dim; ++d) {
    if (std::abs(x(d)) > bound) {
      clipped(d) = std::copysign(bound, x(d));
      ++counts.weight_clips;
    }
  }
  return clipped;
}

using geometry::Vector12d;

constexpr int kPose = neuropnp::kPoseParameters;
constexpr size_t kPoseSize = kPose;

// Bits of the inverse square root's result: 2^40 / ||theta||.
constexpr int kInverseSqrtBits = 40;
// Fraction bits of M in the install.
constexpr int kNormFractionBits = 8;
// The sampling neurons compare 24 random bits against q 2^24.
constexpr int kRandomBits = 24;
// Extra fraction bits of beta / M^2 beyond beta_exp, since M^2 shrinks it.
constexpr int kBetaExtraBits = 8;
// The factored relays (s, c, t) grow to ~ 8 |X~| |theta|: they hold 3 fraction bits fewer than
// theta (measured: without it t saturates at M = 10).
constexpr int kRelayHeadroomBits = 3;

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

uint32_t XorShift32(uint32_t& x) {
  x ^= x << 13;
  x ^= x >> 17;
  x ^= x << 5;
  return x;
}

std::vector<double> RowMajor(const geometry::Matrix12d& M, double scale) {
  std::vector<double> values(kPose * kPose);
  for (int d = 0; d < kPose; ++d) {
    for (int e = 0; e < kPose; ++e) values[static_cast<size_t>(d * kPose + e)] = scale * M(d, e);
  }
  return values;
}

}  // namespace

int64_t ExtraSliceOps(const neuropnp::SynapseUse& use, int weight_slices) {
  return int64_t{weight_slices - 1} * use.data;
}

Loihi2Executor::Loihi2Executor(const neuropnp::NeuroPnPNetwork& network,
                               const HardwareProfile& profile, neuropnp::SynapseLayout layout)
    : network_(network),
      datapath_(profile.datapath),
      topology_(network.topology(layout)),
      fraction_bits_(profile.datapath.state_bits - 1 -
                     static_cast<int>(std::ceil(std::log2(std::max(network.options.norm, 1.0)))) -
                     profile.datapath.state_headroom_bits),
      inverse_sqrt_(profile.datapath.rsqrt_table_entries, profile.datapath.rsqrt_newton_steps) {
  const neuropnp::NeuroPnPOptions& o = network.options;
  const int F = fraction_bits_;
  const int bits = datapath_.weight_bits;
  const int slices = datapath_.weight_slices;
  const double beta_per_norm_sq = o.beta / (o.norm * o.norm);
  if (datapath_.step_mantissa_bits > 0) {
    alpha_ = NormalizedMultiplier(o.alpha, datapath_.step_mantissa_bits);
    beta_ = NormalizedMultiplier(beta_per_norm_sq, datapath_.step_mantissa_bits);
  } else {
    // The paper's alpha_bar = ceil(alpha 2^alpha_exp) and beta_bar = ceil(beta 2^beta_exp), the
    // latter divided by M^2 on the host with kBetaExtraBits more fraction bits.
    alpha_ = {static_cast<int64_t>(std::ceil(std::ldexp(o.alpha, datapath_.alpha_exp))),
              datapath_.alpha_exp};
    const double beta =
        std::ldexp(std::ceil(std::ldexp(o.beta, datapath_.beta_exp)), -datapath_.beta_exp);
    beta_ = {
        std::llround(std::ldexp(beta / (o.norm * o.norm), datapath_.beta_exp + kBetaExtraBits)),
        datapath_.beta_exp + kBetaExtraBits};
  }
  const double alpha = alpha_.value();
  momentum_ =
      NormalizedMultiplier(neuropnp::V2Momentum(o), std::max(datapath_.step_mantissa_bits, 8));
  // ||theta||^2 reaches M^2 (and 4 M^2 with the state headroom): it gets its own fraction bits.
  norm_fraction_bits_ = datapath_.state_bits - 1 -
                        static_cast<int>(std::ceil(std::log2(std::max(o.norm * o.norm, 1.0)))) -
                        2 * datapath_.state_headroom_bits;
  norm_sq_ = std::llround(std::ldexp(o.norm * o.norm, norm_fraction_bits_));
  norm_q8_ = std::llround(std::ldexp(o.norm, kNormFractionBits));
  settled_change_ = std::llround(std::ldexp(o.inner_tolerance * alpha * o.norm, fraction_bits_));
  settled_norm_error_ = std::llround(o.norm_tolerance * static_cast<double>(norm_sq_));
  std::vector<double> object, image, step;
  const double object_bound = CoordinateBound<3>(network.data.object);
  const double image_bound = CoordinateBound<2>(network.data.image);
  for (int i = 0; i < network.correspondences; ++i) {
    const auto index = static_cast<size_t>(i);
    if (topology_.layout() == neuropnp::SynapseLayout::kPaperDense) {
      gated_synapses_.push_back(QuantizeWeightSlices(RowMajor(network.gated_blocks[index], alpha),
                                                     bits, slices, overflow_));
    }
    // The factored layout's weights share one exponent over every correspondence: a gross
    // outlier's far coordinate would set it and round the others to noise. Clipped to the
    // others' range it stays off every pose, so it stays an outlier; without gross outliers
    // nothing is clipped.
    const Eigen::Vector4d Xh =
        ClipCoordinates(network.data.object[index], object_bound, overflow_).homogeneous();
    const Eigen::Vector2d x = ClipCoordinates(network.data.image[index], image_bound, overflow_);
    object.insert(object.end(), Xh.data(), Xh.data() + 4);
    for (int c = 0; c < 4; ++c) step.push_back(alpha * Xh(c));
    image.push_back(x.x());
    image.push_back(x.y());
    const geometry::DltRowPair& A = network.verification_rows[index];
    std::vector<double> rows(2 * kPose);
    for (int r = 0; r < 2; ++r) {
      for (int e = 0; e < kPose; ++e) rows[static_cast<size_t>(r * kPose + e)] = A(r, e);
    }
    verification_rows_.push_back(QuantizeWeightSlices(rows, bits, slices, overflow_));
    depth_rows_.push_back(
        QuantizeWeightSlices({Xh(0), Xh(1), Xh(2), Xh(3)}, bits, slices, overflow_));
  }
  if (topology_.layout() == neuropnp::SynapseLayout::kFactored) {
    object_weights_ = QuantizeWeightSlices(object, bits, slices, overflow_);
    image_weights_ = QuantizeWeightSlices(image, bits, slices, overflow_);
    step_weights_ = QuantizeWeightSlices(step, bits, slices, overflow_);
  }
  // A threshold past what the datapath holds is held as its largest value, which every residual
  // it can hold passes: a huge pixel threshold accepts everything, as on the other backends
  // (llround of a value past 2^63 would be undefined, and was a bound below every residual).
  const double algebraic = std::ldexp(network.algebraic_threshold_sq, F);
  const auto algebraic_cap = static_cast<double>(MaxMagnitude(datapath_.accumulator_bits));
  if (algebraic > algebraic_cap) ++overflow_.state_saturations;
  algebraic_threshold_ = std::llround(std::min(algebraic, algebraic_cap));
  // eps^2 as a 24-bit constant with as many fraction bits as fit (at least none: eps^2 beyond
  // the state's range is held at its top, which accepts every in-front correspondence).
  const double eps_sq_cap = std::ldexp(1.0, datapath_.state_bits - 2);
  if (network.reprojection_threshold_sq > eps_sq_cap) ++overflow_.state_saturations;
  const double eps_sq = std::min(network.reprojection_threshold_sq, eps_sq_cap);
  reprojection_threshold_exp_ =
      datapath_.state_bits - 2 - static_cast<int>(std::ceil(std::log2(std::max(eps_sq, 1e-30))));
  reprojection_threshold_ = std::llround(std::ldexp(eps_sq, reprojection_threshold_exp_));
  generators_.resize(static_cast<size_t>(network.correspondences));
  for (size_t i = 0; i < generators_.size(); ++i) {
    const auto seed = static_cast<uint32_t>(SplitMix64(o.seed ^ SplitMix64(i)));
    generators_[i] = seed != 0 ? seed : 1;  // xorshift's only fixed point is 0
  }
  firing_threshold_ =
      static_cast<uint32_t>(std::llround(std::ldexp(network.sampling_probability, kRandomBits)));
}

Loihi2Executor::State Loihi2Executor::SynapticInput(const std::vector<uint8_t>& gates,
                                                    const State& theta) {
  State input{};
  const int bits = datapath_.state_bits;
  for (size_t i = 0; i < gates.size(); ++i) {
    if (!gates[i]) continue;
    if (topology_.layout() == neuropnp::SynapseLayout::kPaperDense) {
      for (size_t d = 0; d < kPoseSize; ++d)
        input[d] += SlicedDot(gated_synapses_[i], d * kPoseSize, theta, kPoseSize, 0);
      continue;
    }
    // Factored: s = Theta X~, c = [x]_x s, t = [x]_x^T c, input = alpha t X~^T; each relay is a
    // neuron state, saturating at the state width. (u, v) sit at image_weights_[2i], [2i + 1].
    const SlicedWeights& uv = image_weights_;
    const size_t u = i * 2, v = i * 2 + 1;
    int64_t s[3];
    for (size_t a = 0; a < 3; ++a) {
      s[a] = Saturate(SlicedDot(object_weights_, i * 4, &theta[a * 4], 4, -kRelayHeadroomBits),
                      bits, overflow_);
    }
    const int64_t c1 = Saturate(-s[1] + SlicedProduct(uv, v, s[2], 0), bits, overflow_);
    const int64_t c2 = Saturate(s[0] - SlicedProduct(uv, u, s[2], 0), bits, overflow_);
    const int64_t c3 = Saturate(SlicedDot(uv, u, std::array<int64_t, 2>{s[1], -s[0]}, 2, 0), bits,
                                overflow_);  // u s1 - v s0
    const int64_t t[3] = {
        Saturate(c2 - SlicedProduct(uv, v, c3, 0), bits, overflow_),
        Saturate(-c1 + SlicedProduct(uv, u, c3, 0), bits, overflow_),
        Saturate(SlicedDot(uv, u, std::array<int64_t, 2>{-c2, c1}, 2, 0), bits, overflow_)};
    for (size_t a = 0; a < 3; ++a) {
      for (size_t c = 0; c < 4; ++c) {
        input[a * 4 + c] += SlicedProduct(step_weights_, i * 4 + c, t[a], kRelayHeadroomBits);
      }
    }
  }
  return input;
}

std::vector<uint8_t> Loihi2Executor::Sample() {
  if (network_.options.network == neuropnp::NetworkVersion::kV2) {
    std::vector<uint32_t> keys(generators_.size());
    for (size_t i = 0; i < keys.size(); ++i) {
      keys[i] = XorShift32(generators_[i]) >> (32 - neuropnp::kSampleKeyBits);
    }
    return network_.weights.empty()
               ? neuropnp::KWinners(keys, network_.options.sample_size)
               : neuropnp::KWinnersWeighted(keys, network_.weights, network_.options.sample_size);
  }
  std::vector<uint8_t> gates(generators_.size());
  for (size_t i = 0; i < gates.size(); ++i) {
    gates[i] = (XorShift32(generators_[i]) >> (32 - kRandomBits)) < firing_threshold_ ? 1 : 0;
  }
  return gates;
}

Loihi2Executor::State Loihi2Executor::ToState(const Vector12d& p) const {
  State s;
  for (int d = 0; d < kPose; ++d)
    s[static_cast<size_t>(d)] = std::llround(std::ldexp(p(d), fraction_bits_));
  return s;
}

Vector12d Loihi2Executor::FromState(const State& s) const {
  Vector12d p;
  for (int d = 0; d < kPose; ++d)
    p(d) = std::ldexp(static_cast<double>(s[static_cast<size_t>(d)]), -fraction_bits_);
  return p;
}

std::vector<neuropnp::PoseHypothesis> Loihi2Executor::GeneratePoses(
    std::span<const neuropnp::PoseRequest> requests) {
  std::vector<neuropnp::PoseHypothesis> out;
  out.reserve(requests.size());
  for (const auto& request : requests) out.push_back(Generate(request));
  return out;
}

int64_t Loihi2Executor::InverseNorm(const State& theta) const {
  uint64_t norm_sq = 0;
  for (int64_t t : theta) norm_sq += static_cast<uint64_t>(t * t);
  return inverse_sqrt_(norm_sq, kInverseSqrtBits);
}

Loihi2Executor::State Loihi2Executor::Renormalize(const State& x, int64_t inverse_norm) {
  State p;
  for (size_t d = 0; d < kPoseSize; ++d) {
    p[d] = Saturate(ShiftBy(x[d] * norm_q8_ * inverse_norm,
                            fraction_bits_ - kInverseSqrtBits - kNormFractionBits),
                    datapath_.state_bits, overflow_);
  }
  return p;
}

Loihi2Executor::State Loihi2Executor::Install(const State& theta) {
  return Renormalize(theta, InverseNorm(theta));
}

cost::WorkCounts Loihi2Executor::StepWork(int gated) const {
  cost::WorkCounts work = neuropnp::GradientStepWork(topology_, gated);
  neuropnp::SynapseUse use = topology_.gradient_step_always();
  use.synapses += topology_.gradient_step_per_gate().synapses * gated;
  use.data += topology_.gradient_step_per_gate().data * gated;
  work.synaptic_ops += ExtraSliceOps(use, datapath_.weight_slices);
  return work;
}

bool Loihi2Executor::OuterSettled(const State& p, const State& next, cost::WorkCounts& work) {
  // 1 - |p . p'| / M^2 < outer_tolerance, the products summed as ||theta||^2 is.
  const int F = fraction_bits_;
  int64_t dot = 0;
  for (size_t d = 0; d < kPoseSize; ++d) {
    dot += Saturate(ShiftBy(p[d] * next[d], norm_fraction_bits_ - 2 * F),
                    datapath_.spike_payload_bits, overflow_);
  }
  dot = Wrap(dot, datapath_.accumulator_bits, overflow_);
  work += neuropnp::OuterHaltCheckWork(topology_);
  return static_cast<double>(norm_sq_ - std::abs(dot)) <
         network_.options.outer_tolerance * static_cast<double>(norm_sq_);
}

neuropnp::PoseHypothesis Loihi2Executor::GenerateV2(const neuropnp::PoseRequest& request) {
  const neuropnp::NeuroPnPOptions& o = network_.options;
  const neuropnp::Topology& topology = topology_;
  const int bits = datapath_.state_bits;
  neuropnp::PoseHypothesis result;
  result.gated = static_cast<int>(std::count(request.gates.begin(), request.gates.end(), 1));
  const cost::WorkCounts step_work = StepWork(result.gated);

  // The host writes the start state and the step gain kappa_z = alpha_z / alpha.
  const neuropnp::HeavyBallWeights weights =
      neuropnp::V2Weights(o, neuropnp::SumGatedBlocks(network_, request.gates));
  const double kappa = weights.step / alpha_.value();
  const Multiplier gain =
      kappa > 0 ? NormalizedMultiplier(kappa, std::max(datapath_.step_mantissa_bits, 8))
                : Multiplier{};
  result.work += neuropnp::InstallBiasWork(topology);
  State p =
      ToState(request.warm_start.value_or(Vector12d::Constant(o.norm / std::sqrt(double{kPose}))));
  State theta = p, previous = p;
  for (int k = 0; k < o.inverse_iterations; ++k) {
    for (int g = 0; g < o.gradient_steps; ++g) {
      const State synaptic = SynapticInput(request.gates, theta);
      State next;
      for (size_t d = 0; d < kPoseSize; ++d) {
        const int64_t input = Wrap(synaptic[d], datapath_.accumulator_bits, overflow_);
        const int64_t step = ShiftBy(gain.mantissa * input, -gain.shift);
        const int64_t momentum =
            ShiftBy(momentum_.mantissa * (theta[d] - previous[d]), -momentum_.shift);
        next[d] = Saturate(theta[d] - step + momentum, bits, overflow_);
      }
      previous = theta;
      theta = next;
    }
    result.gradient_steps += o.gradient_steps;
    result.work += step_work.Repeated(o.gradient_steps);
    const int64_t inverse_norm = InverseNorm(theta);
    const State installed = Renormalize(theta, inverse_norm);
    ++result.inverse_iterations;
    result.work += neuropnp::InstallBiasWork(topology);
    if (std::all_of(installed.begin(), installed.end(), [](int64_t v) { return v == 0; })) {
      break;  // theta collapsed: keep the last p, as cpu does
    }
    const bool settled = o.halt_on_convergence && OuterSettled(p, installed, result.work);
    previous = Renormalize(previous, inverse_norm);
    p = theta = installed;
    if (settled) break;
  }
  result.p = FromState(p);
  return result;
}

neuropnp::PoseHypothesis Loihi2Executor::Generate(const neuropnp::PoseRequest& request) {
  if (network_.options.network == neuropnp::NetworkVersion::kV2) return GenerateV2(request);
  const neuropnp::NeuroPnPOptions& o = network_.options;
  const neuropnp::Topology& topology = topology_;
  const int F = fraction_bits_;
  const int bits = datapath_.state_bits;
  neuropnp::PoseHypothesis result;
  result.gated = static_cast<int>(std::count(request.gates.begin(), request.gates.end(), 1));
  const cost::WorkCounts step_work = StepWork(result.gated);

  State p =
      ToState(request.warm_start.value_or(Vector12d::Constant(o.norm / std::sqrt(double{kPose}))));
  // Every input of a step is computed from the states the step starts with.
  State theta = p;
  int64_t lambda = 0;
  const bool halting = o.halt_on_convergence;
  const int check_interval = neuropnp::HaltCheckInterval(o.gradient_steps);
  State before{};  // theta before a step that ends at a halting check
  for (int k = 0; k < o.inverse_iterations; ++k) {
    int steps = 0;
    for (int g = 0; g < o.gradient_steps; ++g) {
      if (halting && (steps + 1) % check_interval == 0) before = theta;
      // The gated synapse into theta and the squares into lambda.
      const State synaptic = SynapticInput(request.gates, theta);
      int64_t norm_sq = 0;
      for (int64_t t : theta) {
        norm_sq += Saturate(ShiftBy(t * t, norm_fraction_bits_ - 2 * F),
                            datapath_.spike_payload_bits, overflow_);
      }
      norm_sq = Wrap(norm_sq, datapath_.accumulator_bits, overflow_);
      for (size_t d = 0; d < kPoseSize; ++d) {
        const int64_t input = Wrap(synaptic[d], datapath_.accumulator_bits, overflow_);
        const int64_t coupling =
            ShiftBy(2 * alpha_.mantissa * lambda * theta[d], -(alpha_.shift + F));
        const int64_t bias = ShiftBy(alpha_.mantissa * p[d], -alpha_.shift);
        theta[d] = Saturate(theta[d] - input - coupling + bias, bits, overflow_);
      }
      lambda = Saturate(lambda + ShiftBy(beta_.mantissa * (norm_sq - norm_sq_),
                                         F - norm_fraction_bits_ - beta_.shift),
                        bits, overflow_);
      ++steps;
      if (halting && steps % check_interval == 0) {
        // Each theta whose step moved it more than the settled change flags chi, and lambda
        // while its input (the norm error of the state the step began with) is not settled.
        int unsettled = std::abs(norm_sq - norm_sq_) >= settled_norm_error_ ? 1 : 0;
        for (size_t d = 0; d < kPoseSize; ++d)
          unsettled += std::abs(theta[d] - before[d]) >= settled_change_;
        result.work += neuropnp::InnerHaltCheckWork(topology, unsettled);
        if (unsettled == 0) break;
      }
    }
    result.gradient_steps += steps;
    result.work += step_work.Repeated(steps);
    const State next = Install(theta);
    if (std::all_of(next.begin(), next.end(), [](int64_t v) { return v == 0; })) {
      // theta collapsed: the install keeps the last bias (as cpu does), and it still ran.
      ++result.inverse_iterations;
      result.work += neuropnp::InstallBiasWork(topology);
      break;
    }
    const bool outer_settled = halting && OuterSettled(p, next, result.work);
    p = theta = next;
    ++result.inverse_iterations;
    result.work += neuropnp::InstallBiasWork(topology);
    if (outer_settled) break;
  }
  result.p = FromState(p);
  return result;
}

neuropnp::Verdict Loihi2Executor::Verify(const Vector12d& p_real) {
  const bool reprojection = network_.options.verification == neuropnp::Verification::kReprojection;
  const State p = ToState(p_real);
  const int F = fraction_bits_;
  const int n = network_.correspondences;
  std::vector<int64_t> residual(static_cast<size_t>(n)), depth(static_cast<size_t>(n));
  int in_front = 0;
  for (size_t i = 0; i < residual.size(); ++i) {
    int64_t squares = 0;
    for (size_t r = 0; r < 2; ++r) {
      const int64_t row = Wrap(SlicedDot(verification_rows_[i], r * kPoseSize, p, kPoseSize, 0),
                               datapath_.accumulator_bits, overflow_);
      squares += ShiftBy(row * row, -F);
    }
    residual[i] = Saturate(squares, datapath_.state_bits, overflow_);
    depth[i] =
        Wrap(SlicedDot(depth_rows_[i], 0, &p[8], 4, 0), datapath_.accumulator_bits, overflow_);
    in_front += depth[i] > 0 ? 1 : -1;
  }
  // The depth-weighted rule needs the cheiral sign, a majority vote of the depth neurons.
  const int64_t sign = in_front >= 0 ? 1 : -1;
  neuropnp::Verdict verdict;
  for (int i = 0; i < n; ++i) {
    const auto index = static_cast<size_t>(i);
    int64_t bound = algebraic_threshold_;
    if (reprojection) {
      const int64_t w = sign * depth[index];
      const int64_t w_sq = Saturate(ShiftBy(w * w, -F), datapath_.state_bits, overflow_);
      bound = w > 0 ? ShiftBy(w_sq * reprojection_threshold_, -reprojection_threshold_exp_) : -1;
    }
    const bool inlier = residual[index] <= bound;
    if (inlier) verdict.inliers.push_back(i);
    verdict.truncated_cost += inlier ? static_cast<double>(residual[index]) /
                                           static_cast<double>(std::max<int64_t>(bound, 1))
                                     : 1.0;
  }
  verdict.work = neuropnp::VerificationWork(topology_, static_cast<int>(verdict.inliers.size()));
  // The extra slices of the data synapses theta -> rows (and depths).
  verdict.work.synaptic_ops +=
      ExtraSliceOps(topology_.verification_always(), datapath_.weight_slices);
  return verdict;
}

}  // namespace neuropose::backends::loihi2
