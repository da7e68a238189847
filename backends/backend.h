// The one interface through which callers (the CLI, the evaluation, the daemon) reach a
// pose backend. Backends are stateless between calls and safe to call from several threads.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/host_meters.h"
#include "cost/figures.h"
#include "cost/work_counts.h"
#include "geometry/pose_covariance.h"
#include "geometry/types.h"
#include "neuropnp/stop_condition.h"

namespace neuropose::backends {

// Figures of a backend that runs a neuromorphic network.
struct NetworkFigures {
  int neurons = 0;
  int64_t inverse_iterations = 0;
  int64_t gradient_steps = 0;
  int local_optimization_rounds = 0;
  cost::WorkCounts work;
};

struct SolveResult {
  std::string backend;
  geometry::Pose pose;
  // Inliers of the winning hypothesis, ascending indices into the problem's points.
  std::vector<int> inliers;
  // Hypothesize-and-verify rounds run; 0 when the backend does not report it (OpenCV).
  int hypotheses = 0;
  // True when the final pose came from the EPnP refinement on the inliers.
  bool refined = false;
  // True when SolveFromGuess's guess gave the pose, without a hypothesis of the backend's own.
  bool from_guess = false;
  // Wall time of Solve, milliseconds.
  double compute_ms = 0;
  std::optional<NetworkFigures> network;
  std::optional<cost::ChipFigures> chip;  // when the backend models a chip
  // The pose's covariance and confidence at its inliers (geometry/pose_covariance.h), for
  // every backend made by MakeBackend; absent when the inliers cannot give one.
  std::optional<geometry::PoseUncertainty> uncertainty;
};

class PoseBackend {
 public:
  virtual ~PoseBackend() = default;
  virtual std::string_view name() const = 0;
  // INVALID_ARGUMENT for a malformed problem; NOT_FOUND when no pose explains any point.
  virtual absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                            uint64_t seed) const = 0;
  // Solve, giving up with DEADLINE_EXCEEDED or CANCELLED once `stop` says so, checked at
  // bounded intervals (the daemon's queue passes its job's deadline and cancellation). The
  // default does not check: a backend whose solve is bounded and short (OpenCV's RANSAC).
  virtual absl::StatusOr<SolveResult> SolveUntil(const geometry::PnPProblem& problem, uint64_t seed,
                                                 const neuropnp::StopCondition& /*stop*/) const {
    return Solve(problem, seed);
  }
  // SolveUntil, started from `guess` (a tracker's prediction). The guess is verified the way
  // this backend verifies its hypotheses; when it explains guess.min_inliers correspondences,
  // the pose is refit on them until its inlier set stops changing and returned with
  // from_guess set, and otherwise the backend's full solve runs. The default, for the
  // classical backends: the reprojection test of OpenCV's RANSAC, then Levenberg-Marquardt
  // from the guess (solvePnP's useExtrinsicGuess) on the inliers, re-verified, at most 4
  // rounds. NeuroPnP's backends verify and refit in the network (neuropnp/solver.h).
  virtual absl::StatusOr<SolveResult> SolveFromGuess(const geometry::PnPProblem& problem,
                                                     uint64_t seed,
                                                     const neuropnp::StopCondition& stop,
                                                     const geometry::PoseGuess& guess) const;
};

}  // namespace neuropose::backends
