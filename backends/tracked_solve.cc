#include "backends/tracked_solve.h"

namespace neuropose::backends {

TrackedSolve SolveTracked(const PoseBackend& backend, tracking::PoseTracker& tracker,
                          const geometry::PnPProblem& problem, uint64_t seed,
                          std::optional<int64_t> t_us, const neuropnp::StopCondition& stop) {
  const std::optional<tracking::Prediction> prediction = tracker.Predict(t_us);
  TrackedSolve out{.result = prediction ? backend.SolveFromGuess(problem, seed, stop, *prediction)
                                        : backend.SolveUntil(problem, seed, stop)};
  const absl::StatusCode code = out.result.status().code();
  if (code == absl::StatusCode::kDeadlineExceeded || code == absl::StatusCode::kCancelled) {
    return out;
  }
  out.state = out.result.ok() ? tracker.Update(t_us, out.result->pose, out.result->uncertainty,
                                               static_cast<int>(out.result->inliers.size()),
                                               out.result->from_guess)
                              : tracker.Missed(t_us);
  return out;
}

}  // namespace neuropose::backends
