#include "backends/cpu/cpu_backend.h"

#include "backends/neuropnp_result.h"
#include "base/status_macros.h"
#include "neuropnp/network.h"
#include "neuropnp/solver.h"

namespace neuropose::backends::cpu {

absl::StatusOr<SolveResult> CpuBackend::Run(const geometry::PnPProblem& problem, uint64_t seed,
                                            const neuropnp::StopCondition& stop,
                                            const geometry::PoseGuess* guess) const {
  const Stopwatch stopwatch;
  neuropnp::NeuroPnPOptions options = options_;
  options.seed = seed;
  ASSIGN_OR_RETURN(neuropnp::NeuroPnPNetwork network, neuropnp::BuildNetwork(problem, options));
  CpuExecutor executor(network, stepping_);
  ASSIGN_OR_RETURN(neuropnp::NeuroPnPResult solved,
                   neuropnp::SolveNeuroPnP(network, problem, executor, stop, guess));
  SolveResult result =
      FromNeuroPnP(std::string(name()), std::move(solved), executor.topology().neurons());
  result.compute_ms = stopwatch.ElapsedMs();
  return result;
}

}  // namespace neuropose::backends::cpu
