#include "backends/backend.h"

#include "geometry/epnp_refinement.h"
#include "geometry/metrics.h"

namespace neuropose::backends {

absl::StatusOr<SolveResult> PoseBackend::SolveFromGuess(const geometry::PnPProblem& problem,
                                                        uint64_t seed,
                                                        const neuropnp::StopCondition& stop,
                                                        const geometry::PoseGuess& guess) const {
  constexpr int kRefitRounds = 4;
  const Stopwatch stopwatch;
  std::vector<int> explained = geometry::ReprojectionInliers(problem, guess.pose);
  if (static_cast<int>(explained.size()) >= guess.min_inliers) {
    geometry::VerifiedRefit fit = geometry::RefitUntilStable(
        problem, guess.pose, std::move(explained), kRefitRounds, geometry::RefitMethod::kLm);
    SolveResult result;
    result.backend = std::string(name());
    result.pose = fit.pose;
    result.inliers = std::move(fit.inliers);
    result.hypotheses = 1;
    result.refined = fit.refined;
    result.from_guess = true;
    result.compute_ms = stopwatch.ElapsedMs();
    return result;
  }
  absl::StatusOr<SolveResult> solved = SolveUntil(problem, seed, stop);
  if (solved.ok()) solved->compute_ms = stopwatch.ElapsedMs();  // the guess's test included
  return solved;
}

}  // namespace neuropose::backends
