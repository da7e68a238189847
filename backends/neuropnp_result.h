// The SolveResult of a backend that runs the NeuroPnP network, from the orchestration's result.
#pragma once

#include <string>

#include "backends/backend.h"
#include "neuropnp/solver.h"

namespace neuropose::backends {

// Moves pose, inliers and counts out of `solved`; `neurons` as the executor laid them out.
inline SolveResult FromNeuroPnP(std::string backend, neuropnp::NeuroPnPResult&& solved,
                                int neurons) {
  SolveResult result;
  result.backend = std::move(backend);
  result.pose = solved.pose;
  result.inliers = std::move(solved.inliers);
  result.hypotheses = solved.hypotheses;
  result.refined = solved.refined;
  result.from_guess = solved.from_guess;
  result.network = NetworkFigures{.neurons = neurons,
                                  .inverse_iterations = solved.inverse_iterations,
                                  .gradient_steps = solved.gradient_steps,
                                  .local_optimization_rounds = solved.local_optimization_rounds,
                                  .work = solved.work};
  return result;
}

}  // namespace neuropose::backends
