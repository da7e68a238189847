#include "backends/cpu/cpu_backend.h"

#include "neuropnp/network.h"
#include "neuropnp/solver.h"

namespace neuropose::backends::cpu {

absl::StatusOr<SolveResult> CpuBackend::Solve(const geometry::PnPProblem& problem,
                                              uint64_t seed) const {
  const Stopwatch stopwatch;
  neuropnp::NeuroPnPOptions options = options_;
  options.seed = seed;
  absl::StatusOr<neuropnp::NeuroPnPNetwork> network = neuropnp::BuildNetwork(problem, options);
  if (!network.ok()) return network.status();
  CpuExecutor executor(*network, stepping_);
  absl::StatusOr<neuropnp::NeuroPnPResult> solved =
      neuropnp::SolveNeuroPnP(*network, problem, executor);
  if (!solved.ok()) return solved.status();
  SolveResult result;
  result.backend = std::string(name());
  result.pose = solved->pose;
  result.inliers = std::move(solved->inliers);
  result.hypotheses = solved->hypotheses;
  result.refined = solved->refined;
  result.network = NetworkFigures{.neurons = network->neurons().total(),
                                  .inverse_iterations = solved->inverse_iterations,
                                  .gradient_steps = solved->gradient_steps,
                                  .local_optimization_rounds = solved->local_optimization_rounds,
                                  .work = solved->work};
  result.compute_ms = stopwatch.ElapsedMs();
  return result;
}

}  // namespace neuropose::backends::cpu
