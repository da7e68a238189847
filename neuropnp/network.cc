#include "neuropnp/network.h"

#include <algorithm>
#include <cmath>

#include "geometry/problem_validation.h"

namespace neuropose::neuropnp {
namespace {

constexpr int kPoseParameters = 12;

WorkCounts OneStep(const NeuronCounts& neurons, int active) {
  WorkCounts work;
  work.time_steps = 1;
  work.neuron_updates_active = active;
  work.neuron_updates_inactive = neurons.total() - active;
  return work;
}

}  // namespace

NeuronCounts CountNeurons(int correspondences) {
  const int n = correspondences;
  return {.sampling = n,
          .pose_generation = kPoseParameters * n + kPoseParameters + 1,
          .verification = 2 * n + n + 1,
          .orchestration = 1};
}

absl::StatusOr<NeuroPnPNetwork> BuildNetwork(const geometry::PnPProblem& problem,
                                             const NeuroPnPOptions& options) {
  if (absl::Status status = geometry::ValidateProblem(problem); !status.ok()) return status;
  if (absl::Status status = geometry::ValidateNonCoplanar(problem.points3d); !status.ok()) {
    return status;
  }
  if (!(options.alpha > 0) || !(options.beta > 0) || !(options.norm > 0) ||
      options.inverse_iterations < 1 || options.gradient_steps < 1 || options.hypotheses < 1 ||
      !(options.expected_sample_size > 0)) {
    return absl::InvalidArgumentError(
        "NeuroPnP needs alpha, beta, M, expected sample size > 0 and K, G, L >= 1");
  }
  // Finite and bounded: a step of inf diverges at once, and a schedule of 10^9 steps per
  // hypothesis runs for days (the paper's are K 50, G 1000, L 100).
  if (!(options.alpha <= 1) || !(options.beta <= 100) || !(options.norm <= 1e4) ||
      options.inverse_iterations > 100'000 || options.gradient_steps > 1'000'000 ||
      options.hypotheses > 1'000'000 || !std::isfinite(options.expected_sample_size)) {
    return absl::InvalidArgumentError(
        "NeuroPnP takes alpha <= 1, beta <= 100, M <= 1e4, K <= 1e5, G <= 1e6, L <= 1e6");
  }
  absl::StatusOr<geometry::NormalizedCorrespondences> data =
      geometry::NormalizeCorrespondences(problem);
  if (!data.ok()) return data.status();

  NeuroPnPNetwork network;
  network.correspondences = static_cast<int>(problem.points2d.size());
  network.options = options;
  network.data = *std::move(data);
  network.gated_blocks.reserve(problem.points2d.size());
  network.verification_rows.reserve(problem.points2d.size());
  for (size_t i = 0; i < problem.points2d.size(); ++i) {
    const auto& x = network.data.image[i];
    const auto& X = network.data.object[i];
    network.gated_blocks.push_back(geometry::GatedBlock(x, X));
    network.verification_rows.push_back(geometry::DltRows(x, X));
  }
  network.sampling_probability =
      std::min(1.0, options.expected_sample_size / network.correspondences);
  const double threshold = problem.threshold_px / network.data.pixels_per_unit;
  network.reprojection_threshold_sq = threshold * threshold;
  // r_i scales with ||p||^2 = M^2.
  network.algebraic_threshold_sq =
      kTypicalDepthWeightSq * threshold * threshold * options.norm * options.norm;
  return network;
}

geometry::Matrix12d SumGatedBlocks(const NeuroPnPNetwork& network,
                                   const std::vector<uint8_t>& gates) {
  geometry::Matrix12d Q = geometry::Matrix12d::Zero();
  for (size_t i = 0; i < gates.size(); ++i) {
    if (gates[i]) Q += network.gated_blocks[i];
  }
  return Q;
}

double StepSize(const NeuroPnPOptions& options, const geometry::Matrix12d& gated_sum) {
  if (!options.scale_step_to_spectrum) return options.alpha;
  return 1.0 / (gated_sum.cwiseAbs().rowwise().sum().maxCoeff() + 1.0);
}

WorkCounts SamplingWork(const NeuronCounts& neurons, int gated) {
  WorkCounts work = OneStep(neurons, neurons.sampling + neurons.orchestration);
  // chi invokes the layer; each z_i that fires opens the gates of its 12 theta' neurons.
  work.spikes = 1 + gated;
  work.synaptic_ops = neurons.sampling + kPoseParameters * gated;
  return work;
}

WorkCounts GradientStepWork(const NeuronCounts& neurons, int gated) {
  // theta -> theta' and theta' -> theta: two barrier-synchronized time steps.
  WorkCounts work;
  for (int hop = 0; hop < kPaperHopsPerStep; ++hop) {
    work += OneStep(neurons, neurons.pose_generation + neurons.orchestration);
  }
  const int n = neurons.sampling;
  // Graded spikes: theta (12), the open theta' (12 |z|), lambda (1).
  work.spikes = kPoseParameters + kPoseParameters * gated + 1;
  // theta -> theta' (12N), open theta' -> theta through sigma' (144 |z|),
  // lambda -> theta (12), theta -> lambda through Pi (12).
  work.synaptic_ops = int64_t{kPoseParameters} * n +
                      int64_t{kPoseParameters} * kPoseParameters * gated + 2 * kPoseParameters;
  return work;
}

NeuronCounts CountNeuronsFactored(int correspondences) {
  NeuronCounts counts = CountNeurons(correspondences);
  counts.pose_generation = kFactoredRelayNeurons * correspondences + kPoseParameters + 1;
  return counts;
}

WorkCounts FactoredGradientStepWork(const NeuronCounts& neurons, int gated) {
  const int n = neurons.sampling;
  WorkCounts work;
  // Four hops, each a barrier-synchronized time step with the pose-generation layer active.
  for (int hop = 0; hop < kFactoredHopsPerStep; ++hop) {
    work += OneStep(neurons, neurons.pose_generation + neurons.orchestration);
  }
  // Spikes: theta (12), the open relays (9 |z|), lambda (1).
  work.spikes = kPoseParameters + kFactoredRelayNeurons * gated + 1;
  // theta -> s of every correspondence (12N, the gates act on s), s -> c (6 |z|), c -> t
  // (6 |z|), t -> theta (12 |z|), lambda -> theta (12), theta -> lambda (12).
  work.synaptic_ops = int64_t{kPoseParameters} * n + 24 * int64_t{gated} + 2 * kPoseParameters;
  return work;
}

WorkCounts InstallBiasWork(const NeuronCounts& neurons) {
  WorkCounts work = OneStep(neurons, kPoseParameters + 1 + neurons.orchestration);
  work.spikes = kPoseParameters + 1;
  work.synaptic_ops = kPoseParameters;
  return work;
}

WorkCounts VerificationWork(const NeuronCounts& neurons, int inliers) {
  const int n = neurons.sampling;
  // Step 1: theta -> 2N row neurons. Step 2: rows -> N residual/threshold neurons -> counter.
  WorkCounts work = OneStep(neurons, neurons.verification + neurons.orchestration);
  work += OneStep(neurons, neurons.verification + neurons.orchestration);
  work.spikes = kPoseParameters + 2 * n + inliers + 1;
  work.synaptic_ops = int64_t{kPoseParameters} * 2 * n + 2 * n + inliers;
  return work;
}

WorkCounts InnerHaltCheckWork(const NeuronCounts& neurons, int unsettled) {
  WorkCounts work = OneStep(neurons, kPoseParameters + 1 + neurons.orchestration);
  work.spikes = unsettled;
  work.synaptic_ops = unsettled;
  return work;
}

WorkCounts OuterHaltCheckWork(const NeuronCounts& neurons) {
  WorkCounts work = OneStep(neurons, kPoseParameters + neurons.orchestration);
  work.spikes = kPoseParameters;
  work.synaptic_ops = kPoseParameters;
  return work;
}

int HaltCheckInterval(int gradient_steps) {
  for (int interval = 16; interval > 1; --interval) {
    if (gradient_steps % interval == 0) return interval;
  }
  return 1;
}

}  // namespace neuropose::neuropnp
