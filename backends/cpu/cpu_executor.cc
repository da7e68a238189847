#include "backends/cpu/cpu_executor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "backends/cpu/gradient_lanes.h"
#include "geometry/pose_recovery.h"
#include "neuropnp/sampling.h"

namespace neuropose::backends::cpu {
namespace {

using geometry::Matrix12d;
using geometry::Vector12d;

// Halting is checked at block boundaries only (neuropnp::HaltCheckInterval), to keep the stepping
// loop branch-free.
using neuropnp::HaltCheckInterval;

int CountOpen(const std::vector<uint8_t>& gates) {
  return static_cast<int>(std::count_if(gates.begin(), gates.end(), [](uint8_t g) { return g; }));
}

bool InnerConverged(const neuropnp::NeuroPnPOptions& o, double alpha, double max_change,
                    double norm_error) {
  return o.halt_on_convergence && max_change < o.inner_tolerance * alpha * o.norm &&
         std::fabs(norm_error) < o.norm_tolerance * o.norm * o.norm;
}

bool OuterConverged(const neuropnp::NeuroPnPOptions& o, const Vector12d& previous,
                    const Vector12d& next) {
  return o.halt_on_convergence &&
         1.0 - std::fabs(previous.dot(next)) / (o.norm * o.norm) < o.outer_tolerance;
}

// Bookkeeping of one hypothesis occupying one SIMD lane.
struct Lane {
  int request = -1;  // -1: idle
  int outer = 0;
  int inner = 0;
  double alpha = 0;
  Vector12d p_k;
  neuropnp::PoseHypothesis result;
};

}  // namespace

CpuExecutor::CpuExecutor(const neuropnp::NeuroPnPNetwork& network, Stepping stepping)
    : network_(network),
      topology_(network.topology()),
      stepping_(stepping),
      rng_(network.options.seed) {}

Vector12d CpuExecutor::DefaultStart() const {
  return Vector12d::Constant(network_.options.norm / std::sqrt(12.0));
}

std::vector<uint8_t> CpuExecutor::Sample() {
  if (v2()) {
    return neuropnp::SampleExactly(rng_, network_.correspondences, network_.options.sample_size,
                                   network_.weights);
  }
  return neuropnp::SampleBernoulli(rng_, network_.correspondences, network_.sampling_probability);
}

bool CpuExecutor::v2() const { return network_.options.network == neuropnp::NetworkVersion::kV2; }

// Twice the lanes: with halting, hypotheses end at different times and a lane that finishes
// early takes the next request instead of idling until the slowest one is done.
int CpuExecutor::preferred_batch() const { return stepping_ == Stepping::kFused ? 2 * kLanes : 1; }

std::vector<neuropnp::PoseHypothesis> CpuExecutor::GeneratePoses(
    std::span<const neuropnp::PoseRequest> requests) {
  if (stepping_ == Stepping::kFused)
    return v2() ? GenerateFusedV2(requests) : GenerateFused(requests);
  std::vector<neuropnp::PoseHypothesis> out;
  out.reserve(requests.size());
  for (const auto& request : requests) {
    out.push_back(v2() ? GenerateNeuronByNeuronV2(request) : GenerateNeuronByNeuron(request));
  }
  return out;
}

// One function on purpose: the cpu executor's hot path (bench/neuropnp_bench.cc), its lanes' state
// and the step constants kept in locals across the inner loop.
std::vector<neuropnp::PoseHypothesis> CpuExecutor::GenerateFused(
    std::span<const neuropnp::PoseRequest> requests) {
  const neuropnp::NeuroPnPOptions& o = network_.options;
  const neuropnp::Topology& topology = topology_;
  const StepConstants constants{o.beta / (o.norm * o.norm), o.norm * o.norm};
  const int check_interval = HaltCheckInterval(o.gradient_steps);
  auto state = std::make_unique<GradientLanes>();
  *state = GradientLanes{};
  std::vector<neuropnp::PoseHypothesis> out(requests.size());
  Lane lanes[kLanes];
  size_t next_request = 0;

  auto load = [&](int l) {
    Lane& lane = lanes[l];
    lane = Lane{};
    if (next_request == requests.size()) {
      for (auto& row : state->synapse) row[l] = 0;
      for (int d = 0; d < kParams; ++d) state->theta[d][l] = state->bias[d][l] = 0;
      state->lambda[l] = state->two_alpha[l] = 0;
      return;
    }
    const neuropnp::PoseRequest& request = requests[next_request];
    lane.request = static_cast<int>(next_request++);
    lane.result.gated = CountOpen(request.gates);
    const Matrix12d Q = neuropnp::SumGatedBlocks(network_, request.gates);
    lane.alpha = neuropnp::StepSize(o, Q);
    state->two_alpha[l] = 2 * lane.alpha;
    const Matrix12d S = lane.alpha * (Q - o.shift * Matrix12d::Identity());
    for (int d = 0; d < kParams; ++d) {
      for (int e = 0; e < kParams; ++e) state->synapse[d * kParams + e][l] = S(d, e);
    }
    lane.p_k = request.warm_start.value_or(DefaultStart());
    for (int d = 0; d < kParams; ++d) {
      state->theta[d][l] = lane.p_k(d);
      state->bias[d][l] = lane.alpha * lane.p_k(d);
    }
    state->lambda[l] = 0;
  };
  for (int l = 0; l < kLanes; ++l) load(l);

  BlockChange change;
  while (std::any_of(std::begin(lanes), std::end(lanes),
                     [](const Lane& x) { return x.request >= 0; })) {
    int block = check_interval;
    for (const Lane& lane : lanes) {
      // Stop the block at every lane's next check point, so that where a lane halts does not
      // depend on which other hypotheses share the lane group.
      if (lane.request >= 0) {
        block = std::min(
            {block, check_interval - lane.inner % check_interval, o.gradient_steps - lane.inner});
      }
    }
    StepGradientLanes(*state, block, constants, change);
    for (int l = 0; l < kLanes; ++l) {
      Lane& lane = lanes[l];
      if (lane.request < 0) continue;
      lane.inner += block;
      lane.result.gradient_steps += block;
      lane.result.work += neuropnp::GradientStepWork(topology, lane.result.gated).Repeated(block);
      const bool at_check = lane.inner % check_interval == 0;
      if (lane.inner < o.gradient_steps &&
          !(at_check &&
            InnerConverged(o, lane.alpha, change.max_theta_change[l], change.norm_error[l]))) {
        continue;
      }
      // Install theta as the next bias, renormalized to ||p|| = M.
      Vector12d theta;
      for (int d = 0; d < kParams; ++d) theta(d) = state->theta[d][l];
      const double norm = theta.norm();
      const Vector12d p_next = norm > 0 ? Vector12d(o.norm * theta / norm) : lane.p_k;
      lane.result.work += neuropnp::InstallBiasWork(topology);
      ++lane.result.inverse_iterations;
      const bool outer_done = lane.result.inverse_iterations >= o.inverse_iterations ||
                              OuterConverged(o, lane.p_k, p_next) || !(norm > 0);
      lane.p_k = p_next;
      lane.inner = 0;
      if (outer_done) {
        lane.result.p = p_next;
        out[static_cast<size_t>(lane.request)] = lane.result;
        load(l);
        continue;
      }
      for (int d = 0; d < kParams; ++d) {
        state->theta[d][l] = p_next(d);
        state->bias[d][l] = lane.alpha * p_next(d);
      }
    }
  }
  return out;
}

neuropnp::PoseHypothesis CpuExecutor::GenerateNeuronByNeuron(const neuropnp::PoseRequest& request) {
  const neuropnp::NeuroPnPOptions& o = network_.options;
  const neuropnp::Topology& topology = topology_;
  const int n = network_.correspondences;
  const int check_interval = HaltCheckInterval(o.gradient_steps);
  const size_t gated_size = static_cast<size_t>(kParams) * static_cast<size_t>(n);
  const double alpha = neuropnp::StepSize(o, neuropnp::SumGatedBlocks(network_, request.gates));
  // sigma' = alpha [Q'_1 ... Q'_N]: 12 x 12N, one column per theta' neuron.
  Eigen::MatrixXd sigma(kParams, static_cast<Eigen::Index>(gated_size));
  for (int i = 0; i < n; ++i) {
    sigma.block<kParams, kParams>(0, kParams * i) =
        alpha * network_.gated_blocks[static_cast<size_t>(i)];
  }
  neuropnp::PoseHypothesis result;
  result.gated = CountOpen(request.gates);
  Vector12d p_k = request.warm_start.value_or(DefaultStart());
  Vector12d theta = p_k;
  Eigen::VectorXd theta_gated(static_cast<Eigen::Index>(gated_size));
  double lambda = 0;
  for (int k = 0; k < o.inverse_iterations; ++k) {
    for (int g = 0; g < o.gradient_steps; ++g) {
      // theta'_{i,d} <- z_i theta_d
      for (int i = 0; i < n; ++i) {
        theta_gated.segment<kParams>(kParams * i) =
            request.gates[static_cast<size_t>(i)] ? theta : Vector12d::Zero();
      }
      const Vector12d next = theta - sigma * theta_gated + alpha * o.shift * theta -
                             2 * alpha * lambda * theta + alpha * p_k;
      const double max_change = (next - theta).cwiseAbs().maxCoeff();
      lambda += o.beta * (theta.squaredNorm() - o.norm * o.norm) / (o.norm * o.norm);
      theta = next;
      ++result.gradient_steps;
      result.work += neuropnp::GradientStepWork(topology, result.gated);
      if ((g + 1) % check_interval == 0 &&
          InnerConverged(o, alpha, max_change, theta.squaredNorm() - o.norm * o.norm)) {
        break;
      }
    }
    const double norm = theta.norm();
    const Vector12d p_next = norm > 0 ? Vector12d(o.norm * theta / norm) : p_k;
    result.work += neuropnp::InstallBiasWork(topology);
    ++result.inverse_iterations;
    const bool converged = OuterConverged(o, p_k, p_next);
    p_k = theta = p_next;
    if (converged || !(norm > 0)) break;
  }
  result.p = p_k;
  return result;
}

// v2 (neuropnp/network.h): heavy-ball steps on alpha_z Q_z; every G steps an install
// renormalizes theta and its previous value to ||theta|| = M; a lane ends after K installs or,
// with halting, at the install that moved p by less than the outer tolerance. (A test on the
// step itself would not do: with sigma_min(Q_z) > 0 the norm keeps shrinking slowly.)
std::vector<neuropnp::PoseHypothesis> CpuExecutor::GenerateFusedV2(
    std::span<const neuropnp::PoseRequest> requests) {
  const neuropnp::NeuroPnPOptions& o = network_.options;
  const neuropnp::Topology& topology = topology_;
  auto state = std::make_unique<GradientLanes>();
  *state = GradientLanes{};
  std::vector<neuropnp::PoseHypothesis> out(requests.size());
  Lane lanes[kLanes];
  size_t next_request = 0;

  auto set_theta = [&](int l, const Vector12d& theta, const Vector12d& previous) {
    for (int d = 0; d < kParams; ++d) {
      state->theta[d][l] = theta(d);
      state->previous[d][l] = previous(d);
    }
  };
  auto load = [&](int l) {
    Lane& lane = lanes[l];
    lane = Lane{};
    if (next_request == requests.size()) {
      for (auto& row : state->synapse) row[l] = 0;
      set_theta(l, Vector12d::Zero(), Vector12d::Zero());
      state->self[l] = state->momentum[l] = 0;
      return;
    }
    const neuropnp::PoseRequest& request = requests[next_request];
    lane.request = static_cast<int>(next_request++);
    lane.result.gated = CountOpen(request.gates);
    const Matrix12d Q = neuropnp::SumGatedBlocks(network_, request.gates);
    const neuropnp::HeavyBallWeights weights = neuropnp::V2Weights(o, Q);
    lane.alpha = weights.step;
    state->self[l] = weights.self;
    state->momentum[l] = weights.momentum;
    for (int d = 0; d < kParams; ++d) {
      for (int e = 0; e < kParams; ++e) state->synapse[d * kParams + e][l] = weights.step * Q(d, e);
    }
    lane.p_k = request.warm_start.value_or(DefaultStart());
    set_theta(l, lane.p_k, lane.p_k);
  };
  for (int l = 0; l < kLanes; ++l) load(l);

  // Lanes start and install together: every block is G steps.
  while (std::any_of(std::begin(lanes), std::end(lanes),
                     [](const Lane& x) { return x.request >= 0; })) {
    StepHeavyBallLanes(*state, o.gradient_steps);
    for (int l = 0; l < kLanes; ++l) {
      Lane& lane = lanes[l];
      if (lane.request < 0) continue;
      lane.result.gradient_steps += o.gradient_steps;
      lane.result.work +=
          neuropnp::GradientStepWork(topology, lane.result.gated).Repeated(o.gradient_steps);
      Vector12d theta, previous;
      for (int d = 0; d < kParams; ++d) {
        theta(d) = state->theta[d][l];
        previous(d) = state->previous[d][l];
      }
      const double norm = theta.norm();
      const double scale = norm > 0 ? o.norm / norm : 0;
      const Vector12d p_next = norm > 0 ? Vector12d(scale * theta) : lane.p_k;
      lane.result.work += neuropnp::InstallBiasWork(topology);
      ++lane.result.inverse_iterations;
      const bool settled = OuterConverged(o, lane.p_k, p_next);
      lane.p_k = p_next;
      if (settled || !(norm > 0) || lane.result.inverse_iterations >= o.inverse_iterations) {
        lane.result.p = p_next;
        out[static_cast<size_t>(lane.request)] = lane.result;
        load(l);
        continue;
      }
      set_theta(l, scale * theta, scale * previous);
    }
  }
  return out;
}

neuropnp::PoseHypothesis CpuExecutor::GenerateNeuronByNeuronV2(
    const neuropnp::PoseRequest& request) {
  const neuropnp::NeuroPnPOptions& o = network_.options;
  const int n = network_.correspondences;
  const size_t gated_size = static_cast<size_t>(kParams) * static_cast<size_t>(n);
  const neuropnp::HeavyBallWeights weights =
      neuropnp::V2Weights(o, neuropnp::SumGatedBlocks(network_, request.gates));
  // sigma' = alpha_z [Q'_1 ... Q'_N]: 12 x 12N, one column per theta' neuron.
  Eigen::MatrixXd sigma(kParams, static_cast<Eigen::Index>(gated_size));
  for (int i = 0; i < n; ++i) {
    sigma.block<kParams, kParams>(0, kParams * i) =
        weights.step * network_.gated_blocks[static_cast<size_t>(i)];
  }
  neuropnp::PoseHypothesis result;
  result.gated = CountOpen(request.gates);
  Vector12d p_k = request.warm_start.value_or(DefaultStart());
  Vector12d theta = p_k;
  Vector12d previous = theta;
  Eigen::VectorXd theta_gated(static_cast<Eigen::Index>(gated_size));
  for (int k = 0; k < o.inverse_iterations; ++k) {
    for (int g = 0; g < o.gradient_steps; ++g) {
      // theta'_{i,d} <- z_i theta_d
      for (int i = 0; i < n; ++i) {
        theta_gated.segment<kParams>(kParams * i) =
            request.gates[static_cast<size_t>(i)] ? theta : Vector12d::Zero();
      }
      const Vector12d next =
          weights.self * theta - sigma * theta_gated - weights.momentum * previous;
      previous = theta;
      theta = next;
      ++result.gradient_steps;
      result.work += neuropnp::GradientStepWork(topology_, result.gated);
    }
    const double norm = theta.norm();
    result.work += neuropnp::InstallBiasWork(topology_);
    ++result.inverse_iterations;
    if (!(norm > 0)) break;
    theta *= o.norm / norm;
    previous *= o.norm / norm;
    const bool settled = OuterConverged(o, p_k, theta);
    p_k = theta;
    if (settled) break;
  }
  result.p = p_k;
  return result;
}

neuropnp::Verdict CpuExecutor::Verify(const Vector12d& p) {
  const bool reprojection = network_.options.verification == neuropnp::Verification::kReprojection;
  const double threshold_sq =
      reprojection ? network_.reprojection_threshold_sq : network_.algebraic_threshold_sq;
  // Depth-weighted verification needs the cheiral sign of p; the algebraic rule is sign-free.
  const double sign = reprojection ? geometry::CheiralSign(p, network_.data.object) : 1.0;
  neuropnp::Verdict verdict;
  for (int i = 0; i < network_.correspondences; ++i) {
    const auto index = static_cast<size_t>(i);
    const double residual = (network_.verification_rows[index] * p).squaredNorm();
    double bound = threshold_sq;
    if (reprojection) {
      const double depth = sign * p.segment<4>(8).dot(network_.data.object[index].homogeneous());
      bound = depth > 0 ? threshold_sq * depth * depth : -1;
    }
    const bool inlier = residual <= bound;
    if (inlier) verdict.inliers.push_back(i);
    verdict.truncated_cost +=
        inlier ? residual / std::max(bound, std::numeric_limits<double>::min()) : 1.0;
  }
  verdict.work = neuropnp::VerificationWork(topology_, static_cast<int>(verdict.inliers.size()));
  return verdict;
}

}  // namespace neuropose::backends::cpu
