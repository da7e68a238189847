#include "neuropnp/network.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include <Eigen/LU>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/camera.h"
#include "geometry/problem_validation.h"
#include "neuropnp/sampling.h"

namespace neuropose::neuropnp {
namespace {

// One barrier-synchronized time step of the whole network with `active` neurons invoked.
cost::WorkCounts OneStep(const Topology& topology, int active) {
  cost::WorkCounts work;
  work.time_steps = 1;
  work.neuron_updates_active = active;
  work.neuron_updates_inactive = topology.neurons() - active;
  return work;
}

// b = (1 - g)^2 / 4 and r, the larger root of r^2 - r + b (network.h).
struct HeavyBallConstants {
  double b, r;
};
HeavyBallConstants HeavyBallFor(double gap) {
  const double b = (1 - gap) * (1 - gap) / 4;
  return {b, (1 + std::sqrt(std::max(0.0, 1 - 4 * b))) / 2};
}

// The affine camera of the weighted points (x' ~ M X'), or nothing when their X' do not span 3D.
std::optional<AffineCamera> FitAffine(const geometry::NormalizedCorrespondences& data,
                                      const std::vector<double>& weights) {
  Eigen::Matrix<double, 2, 3> xX = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Matrix3d XX = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < weights.size(); ++i) {
    if (weights[i] <= 0) continue;
    xX += weights[i] * data.image[i] * data.object[i].transpose();
    XX += weights[i] * data.object[i] * data.object[i].transpose();
  }
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(XX);
  if (!lu.isInvertible()) return std::nullopt;
  const AffineCamera M = xX * lu.inverse();
  if (!M.allFinite()) return std::nullopt;
  return M;
}

// The median residual norm of the points under M (+inf when one is not finite); `sorted` is
// scratch of the same size.
double MedianResidual(const geometry::NormalizedCorrespondences& data, const AffineCamera& M,
                      std::vector<double>& residuals, std::vector<double>& sorted) {
  for (size_t i = 0; i < residuals.size(); ++i) {
    residuals[i] = (data.image[i] - M * data.object[i]).norm();
    if (!std::isfinite(residuals[i])) return std::numeric_limits<double>::infinity();
  }
  sorted = residuals;
  const auto middle = sorted.begin() + static_cast<long>(sorted.size() / 2);
  std::nth_element(sorted.begin(), middle, sorted.end());
  return *middle;
}

}  // namespace

double EstimateDepthWeightSq(const geometry::NormalizedCorrespondences& data) {
  const size_t n = data.image.size();
  if (n < 4 || data.object.size() != n) return kTypicalDepthWeightSq;
  std::vector<double> residuals(n), sorted(n), weights(n, 0.0);
  // Start: least median of squares over affine fits to 3-point samples (3 is the minimum: M has
  // 6 entries), so that outliers of any size, in up to half of the points, cannot steer it.
  std::optional<AffineCamera> best;
  double best_median = std::numeric_limits<double>::infinity();
  std::mt19937 rng(static_cast<uint32_t>(n));  // deterministic per problem size
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  constexpr int kSamples = 256;
  for (int s = 0; s < kSamples; ++s) {
    size_t sample[3];
    for (int drawn = 0; drawn < 3;) {
      const size_t i = pick(rng);
      if (weights[i] == 0) {
        weights[i] = 1;
        sample[drawn++] = i;
      }
    }
    const std::optional<AffineCamera> M = FitAffine(data, weights);
    for (size_t i : sample) weights[i] = 0;
    if (!M) continue;
    const double median = MedianResidual(data, *M, residuals, sorted);
    if (median < best_median) {
      best_median = median;
      best = M;
    }
  }
  if (!best) return kTypicalDepthWeightSq;
  // Then Tukey's biweight at 4.685 robust standard deviations: the residuals are 2D norms, whose
  // median is sqrt(2 ln 2) = 1.1774 sigma for Gaussian errors.
  AffineCamera M = *best;
  double median = best_median;
  constexpr int kRounds = 6;
  for (int round = 0; round < kRounds && median > 0 && std::isfinite(median); ++round) {
    const double cut = 4.685 * median / 1.1774;
    int kept = 0;
    for (size_t i = 0; i < n; ++i) {
      const double u = residuals[i] / cut;
      weights[i] = u < 1 ? (1 - u * u) * (1 - u * u) : 0;
      kept += weights[i] > 0 ? 1 : 0;
    }
    if (kept < 4) break;
    const std::optional<AffineCamera> refit = FitAffine(data, weights);
    if (!refit) break;
    M = *refit;
    median = MedianResidual(data, M, residuals, sorted);
  }
  return 1.0 / (1.0 + M.squaredNorm());
}

absl::StatusOr<NeuroPnPNetwork> BuildNetwork(const geometry::PnPProblem& problem,
                                             const NeuroPnPOptions& options) {
  RETURN_IF_ERROR(geometry::ValidateProblem(problem));
  RETURN_IF_ERROR(geometry::ValidateNonCoplanar(problem.points3d));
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
  const int n = static_cast<int>(problem.points2d.size());
  if (options.network == NetworkVersion::kV2) {
    if (options.sample_size < geometry::kMinCorrespondences || options.sample_size > n) {
      return absl::InvalidArgumentError(
          absl::StrCat("NeuroPnP v2 needs a sample size m in [6, N]; got m = ", options.sample_size,
                       " for N = ", n));
    }
    if (!(options.momentum_gap > 0 && options.momentum_gap <= 1) || options.refit_rounds < 0 ||
        options.refit_rounds > 100) {
      return absl::InvalidArgumentError(
          "NeuroPnP v2 needs a momentum gap in (0, 1] and refit rounds in [0, 100]");
    }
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
  if (options.network == NetworkVersion::kV2) {
    network.weights = problem.weights;
    int positive = 0;
    for (double w : network.weights) positive += w > 0 ? 1 : 0;
    if (!network.weights.empty() && positive < options.sample_size) {
      return absl::InvalidArgumentError(absl::StrCat(
          "weights: only ", positive, " are positive for samples of m = ", options.sample_size));
    }
    // A pixel is 1/fx in x and 1/fy in y: weighting the y row (v P3.X - P2.X) by fy and the x
    // row (P1.X - u P3.X) by fx, over their geometric mean that pixels_per_unit holds, makes
    // the reprojection rule the pixel threshold whatever the aspect of the focal lengths.
    const double mean_focal = geometry::GeometricMeanFocal(problem.camera);
    const double wy = problem.camera.K(1, 1) / mean_focal, wx = problem.camera.K(0, 0) / mean_focal;
    for (geometry::DltRowPair& rows : network.verification_rows) {
      rows.row(0) *= wy;
      rows.row(1) *= wx;
    }
  }
  network.sampling_probability =
      options.network == NetworkVersion::kV2
          ? static_cast<double>(options.sample_size) / network.correspondences
          : std::min(1.0, options.expected_sample_size / network.correspondences);
  const double threshold = problem.threshold_px / network.data.pixels_per_unit;
  network.reprojection_threshold_sq = threshold * threshold;
  // r_i scales with ||p||^2 = M^2.
  const double depth_weight_sq = options.verification == Verification::kAlgebraic &&
                                         options.depth_weight == DepthWeight::kEstimated
                                     ? EstimateDepthWeightSq(network.data)
                                     : kTypicalDepthWeightSq;
  network.algebraic_threshold_sq =
      depth_weight_sq * threshold * threshold * options.norm * options.norm;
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

double V2Momentum(const NeuroPnPOptions& options) {
  const auto [b, r] = HeavyBallFor(options.momentum_gap);
  return b / (r * r);
}

HeavyBallWeights V2Weights(const NeuroPnPOptions& options, const geometry::Matrix12d& gated_sum) {
  const double bound = gated_sum.cwiseAbs().rowwise().sum().maxCoeff();
  const double r = HeavyBallFor(options.momentum_gap).r;
  HeavyBallWeights weights;
  // An empty sample (no open gate) has Q_z = 0: any step keeps theta where it is.
  weights.step = bound > 0 ? 1 / (r * bound) : 0;
  weights.momentum = V2Momentum(options);
  weights.self = 1 + weights.momentum;
  return weights;
}

cost::WorkCounts SamplingWork(const Topology& topology, int gated) {
  const NeuronCounts neurons = topology.counts();
  if (topology.network() == NetworkVersion::kV2) {
    cost::WorkCounts search = OneStep(topology, neurons.sampling + neurons.orchestration);
    search.spikes = 1 + neurons.sampling;
    search.synaptic_ops = 2 * int64_t{neurons.sampling};
    cost::WorkCounts work = search.Repeated(kSampleKeyBits);
    cost::WorkCounts open = OneStep(topology, neurons.sampling + neurons.orchestration);
    open.spikes = gated;
    open.synaptic_ops = topology.sampling_per_gate().synapses * gated;
    return work += open;
  }
  cost::WorkCounts work = OneStep(topology, neurons.sampling + neurons.orchestration);
  // chi invokes the layer; each z_i that fires opens the gates of its relays.
  work.spikes = 1 + gated;
  work.synaptic_ops = neurons.sampling + topology.sampling_per_gate().synapses * gated;
  return work;
}

cost::WorkCounts GradientStepWork(const Topology& topology, int gated) {
  const NeuronCounts neurons = topology.counts();
  // One barrier-synchronized time step per synaptic hop, the pose-generation layer active.
  cost::WorkCounts work;
  for (int hop = 0; hop < topology.hops_per_gradient_step(); ++hop) {
    work += OneStep(topology, neurons.pose_generation + neurons.orchestration);
  }
  // Graded spikes: theta (12), the open relays, lambda (1; not in v2).
  const int lambda = topology.network() == NetworkVersion::kV2 ? 0 : 1;
  work.spikes = kPoseParameters + int64_t{topology.relays_per_correspondence()} * gated + lambda;
  work.synaptic_ops =
      topology.gradient_step_always().synapses + topology.gradient_step_per_gate().synapses * gated;
  return work;
}

cost::WorkCounts InstallBiasWork(const Topology& topology) {
  cost::WorkCounts work = OneStep(topology, kPoseParameters + 1 + topology.counts().orchestration);
  work.spikes = kPoseParameters + 1;
  work.synaptic_ops = kPoseParameters;
  return work;
}

cost::WorkCounts VerificationWork(const Topology& topology, int inliers) {
  const NeuronCounts neurons = topology.counts();
  // Step 1: theta -> the rows (and depths). Step 2: those -> the residual/threshold neurons ->
  // the counter.
  cost::WorkCounts work = OneStep(topology, neurons.verification + neurons.orchestration);
  work += OneStep(topology, neurons.verification + neurons.orchestration);
  const int senders = topology.group(GroupId::kRows).size + topology.group(GroupId::kDepths).size;
  work.spikes = kPoseParameters + senders + inliers + 1;
  work.synaptic_ops = topology.verification_always().synapses + inliers;
  return work;
}

cost::WorkCounts InnerHaltCheckWork(const Topology& topology, int unsettled) {
  cost::WorkCounts work = OneStep(topology, kPoseParameters + 1 + topology.counts().orchestration);
  work.spikes = unsettled;
  work.synaptic_ops = unsettled;
  return work;
}

cost::WorkCounts OuterHaltCheckWork(const Topology& topology) {
  cost::WorkCounts work = OneStep(topology, kPoseParameters + topology.counts().orchestration);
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
