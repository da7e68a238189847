// The `loihi2` executor: the NeuroPnP network stepped under Loihi 2's integer datapath
// (HardwareProfile::datapath):
//   - weights as 8-bit mantissas with one exponent per synapse group (block floating point,
//     chosen per problem), accumulated as (W s) << exp into a dendrite that wraps at the
//     accumulator width. neuropnp::SynapseLayout picks the pose-generation synapse: the paper's
//     dense sigma' (alpha Q'_i, one group per correspondence) or the factored one of network.h (u,
//     v and X~ as weights);
//   - theta and lambda as 24-bit saturating states whose fraction bits are chosen from M
//     (DatapathProfile::state_headroom_bits);
//   - every data weight group (X~, u and v, alpha X~, the verification rows, the dense sigma')
//     carried by DatapathProfile::weight_slices parallel 8-bit groups (the second holds the
//     first's rounding residual), whose extra synapses and synaptic ops are counted;
//   - alpha and beta / M^2 as neuron-program multipliers, mantissas of step_mantissa_bits bits
//     rounded to nearest (or the paper's alpha_bar = ceil(alpha 2^alpha_exp) when it is 0),
//     applied by shifts;
//   - each gradient step reads the states it began with; its synaptic hops are counted as
//     barrier-synchronized time steps by the work model (not pipelined);
//   - the install p = M theta / ||theta|| by a division-free inverse square root;
//   - the sampling layer from per-neuron xorshift32 generators, compared against q 2^24.
//   - halting (options.halt_on_convergence, beyond the paper's fixed schedule): the cpu
//     executor's tests in integers, every neuropnp::HaltCheckInterval steps |theta(t+1) -
//     theta(t)| against inner_tolerance alpha M and | ||theta||^2 - M^2 | against
//     norm_tolerance M^2, at an install 1 - |p . p'| / M^2 against outer_tolerance; each check
//     is booked as a time step (neuropnp::InnerHaltCheckWork, OuterHaltCheckWork). The 13
//     synapses the flags take into chi are not in the chip mapping (< 1% of its synapses).
//   - the v2 network (neuropnp/network.h): the k-winners-take-all sampler on the same
//     generators' 24-bit keys; heavy-ball steps theta + gamma (theta - theta(t-1)) - kappa_z
//     (alpha Q_z theta), where the weights carry the profile's alpha as for the paper, gamma is a
//     multiplier of step_mantissa_bits, and kappa_z = alpha_z / alpha is a per-hypothesis gain
//     on the synaptic input that the host writes with the sample (alpha_z from ||Q_z||_inf, as on
//     cpu), booked as one install; an install renormalizes theta and theta(t-1) by one factor.
//     The extra state of the 12 theta neurons is not a constraint the chip mapping models.
// The shift mu must be 0.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "backends/loihi2/fixed_point.h"
#include "backends/loihi2/hardware_profile.h"
#include "neuropnp/executor.h"
#include "neuropnp/network.h"
#include "neuropnp/topology.h"

namespace neuropose::backends::loihi2 {

// Synaptic ops that weight_slices > 1 adds to the work model's count (which counts one synapse
// per weight): one more op per extra slice of every data synapse a message crosses.
int64_t ExtraSliceOps(const neuropnp::SynapseUse& use, int weight_slices);

class Loihi2Executor final : public neuropnp::Executor {
 public:
  // `network` and `profile` must outlive the executor. Precondition: network.options.shift == 0.
  Loihi2Executor(const neuropnp::NeuroPnPNetwork& network, const HardwareProfile& profile,
                 neuropnp::SynapseLayout layout = neuropnp::SynapseLayout::kFactored);

  std::string_view name() const override { return "loihi2"; }
  const neuropnp::Topology& topology() const override { return topology_; }
  std::vector<uint8_t> Sample() override;
  std::vector<neuropnp::PoseHypothesis> GeneratePoses(
      std::span<const neuropnp::PoseRequest> requests) override;
  neuropnp::Verdict Verify(const geometry::Vector12d& p) override;

  // Clips and wraps so far, quantization included.
  const OverflowCounts& overflow() const { return overflow_; }

 private:
  using State = std::array<int64_t, neuropnp::kPoseParameters>;

  neuropnp::PoseHypothesis Generate(const neuropnp::PoseRequest& request);
  neuropnp::PoseHypothesis GenerateV2(const neuropnp::PoseRequest& request);
  // One gradient step's work with `gated` open gates, the extra weight slices included.
  cost::WorkCounts StepWork(int gated) const;
  // The install's outer halting test, 1 - |p . next| / M^2 < outer_tolerance in the datapath;
  // books its time step in `work`.
  bool OuterSettled(const State& p, const State& next, cost::WorkCounts& work);
  // ||theta||^-1 as the install applies it, and x scaled by it to norm M.
  int64_t InverseNorm(const State& theta) const;
  State Renormalize(const State& x, int64_t inverse_norm);
  // The pose-generation synapse's input to theta from the open gates, in state units.
  State SynapticInput(const std::vector<uint8_t>& gates, const State& theta);
  State Install(const State& theta);
  State ToState(const geometry::Vector12d& p) const;
  geometry::Vector12d FromState(const State& s) const;

  const neuropnp::NeuroPnPNetwork& network_;
  const DatapathProfile& datapath_;
  neuropnp::Topology topology_;
  int fraction_bits_;
  // alpha, and beta / M^2, as mantissa * 2^-shift; v2's momentum gamma.
  Multiplier alpha_;
  Multiplier beta_;
  Multiplier momentum_;
  int norm_fraction_bits_;  // of ||theta||^2
  int64_t norm_sq_;         // M^2 with norm_fraction_bits_
  int64_t norm_q8_;         // M with 8 fraction bits
  // Halting limits: the settled change of a theta (state units) and norm error (as norm_sq_).
  int64_t settled_change_;
  int64_t settled_norm_error_;
  // kPaperDense, per correspondence: sigma' block (144 weights).
  std::vector<SlicedWeights> gated_synapses_;
  // kFactored: X~ of every correspondence (4N weights, theta -> s), (u, v) (2N, s -> c -> t)
  // and alpha X~ (4N, t -> theta), one group each.
  SlicedWeights object_weights_;
  SlicedWeights image_weights_;
  SlicedWeights step_weights_;
  // Per correspondence: the two verification rows (24 weights) and the depth row X~ (4).
  std::vector<SlicedWeights> verification_rows_;
  std::vector<SlicedWeights> depth_rows_;
  int64_t algebraic_threshold_;     // eps^2 in state units
  int64_t reprojection_threshold_;  // eps^2 with reprojection_threshold_exp_ fraction bits
  int reprojection_threshold_exp_;
  std::vector<uint32_t> generators_;
  uint32_t firing_threshold_;  // q 2^24
  InverseSqrt inverse_sqrt_;
  OverflowCounts overflow_;
};

}  // namespace neuropose::backends::loihi2
