// The base of the backends that run the NeuroPnP network (cpu, loihi2): a solve with or
// without a guess is one run of neuropnp::SolveNeuroPnP, which verifies and refits the guess in
// the network.
#pragma once

#include "backends/backend.h"

namespace neuropose::backends {

class NetworkBackend : public PoseBackend {
 public:
  absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                    uint64_t seed) const final {
    return Run(problem, seed, {}, nullptr);
  }
  absl::StatusOr<SolveResult> SolveUntil(const geometry::PnPProblem& problem, uint64_t seed,
                                         const neuropnp::StopCondition& stop) const final {
    return Run(problem, seed, stop, nullptr);
  }
  absl::StatusOr<SolveResult> SolveFromGuess(const geometry::PnPProblem& problem, uint64_t seed,
                                             const neuropnp::StopCondition& stop,
                                             const geometry::PoseGuess& guess) const final {
    return Run(problem, seed, stop, &guess);
  }

 protected:
  // `guess` null: a full solve.
  virtual absl::StatusOr<SolveResult> Run(const geometry::PnPProblem& problem, uint64_t seed,
                                          const neuropnp::StopCondition& stop,
                                          const geometry::PoseGuess* guess) const = 0;
};

}  // namespace neuropose::backends
