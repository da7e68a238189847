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
  geometry::Pose pose = guess.pose;
  std::vector<int> inliers = geometry::ReprojectionInliers(problem, pose);
  bool refined = false;
  for (int round = 0; round < kRefitRounds; ++round) {
    if (static_cast<int>(inliers.size()) < guess.min_inliers) break;
    absl::StatusOr<geometry::Pose> refit = geometry::RefineWithLm(problem, inliers, pose);
    if (!refit.ok()) break;
    std::vector<int> explained = geometry::ReprojectionInliers(problem, *refit);
    if (explained.size() < inliers.size()) break;  // keep the pose that explains more
    pose = *refit;
    refined = true;
    const bool same = explained == inliers;
    inliers = std::move(explained);
    if (same) break;
  }
  if (static_cast<int>(inliers.size()) >= guess.min_inliers) {
    SolveResult result;
    result.backend = std::string(name());
    result.pose = pose;
    result.inliers = std::move(inliers);
    result.hypotheses = 1;
    result.refined = refined;
    result.from_guess = true;
    result.compute_ms = stopwatch.ElapsedMs();
    return result;
  }
  absl::StatusOr<SolveResult> solved = SolveUntil(problem, seed, stop);
  if (solved.ok()) solved->compute_ms = stopwatch.ElapsedMs();  // the guess's test included
  return solved;
}

}  // namespace neuropose::backends
