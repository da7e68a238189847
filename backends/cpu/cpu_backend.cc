#include "backends/cpu/cpu_backend.h"

#include "backends/neuropnp_result.h"
#include "neuropnp/network.h"
#include "neuropnp/solver.h"

namespace neuropose::backends::cpu {

absl::StatusOr<SolveResult> CpuBackend::SolveUntil(const geometry::PnPProblem& problem,
                                                   uint64_t seed,
                                                   const neuropnp::StopCondition& stop) const {
  const Stopwatch stopwatch;
  neuropnp::NeuroPnPOptions options = options_;
  options.seed = seed;
  absl::StatusOr<neuropnp::NeuroPnPNetwork> network = neuropnp::BuildNetwork(problem, options);
  if (!network.ok()) return network.status();
  CpuExecutor executor(*network, stepping_);
  absl::StatusOr<neuropnp::NeuroPnPResult> solved =
      neuropnp::SolveNeuroPnP(*network, problem, executor, stop);
  if (!solved.ok()) return solved.status();
  SolveResult result =
      FromNeuroPnP(std::string(name()), *std::move(solved), executor.topology().neurons());
  result.compute_ms = stopwatch.ElapsedMs();
  return result;
}

}  // namespace neuropose::backends::cpu
