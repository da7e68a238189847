// One frame of a track on a backend: solved from the tracker's prediction when it has one
// (PoseBackend::SolveFromGuess), in full otherwise, and the tracker told what came of it. The
// daemon's tracked streams, `neuropose solve --track`, the evaluation and the benchmark all
// solve tracked frames through this.
#pragma once

#include <cstdint>
#include <optional>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "neuropnp/stop_condition.h"
#include "tracking/pose_tracker.h"

namespace neuropose::backends {

struct TrackedSolve {
  absl::StatusOr<SolveResult> result;
  tracking::TrackState state = tracking::TrackState::kLost;
};

// A solve given up (DEADLINE_EXCEEDED, CANCELLED) is LOST and says nothing of the object: the
// tracker is left as it was.
TrackedSolve SolveTracked(const PoseBackend& backend, tracking::PoseTracker& tracker,
                          const geometry::PnPProblem& problem, uint64_t seed,
                          std::optional<int64_t> t_us, const neuropnp::StopCondition& stop = {});

}  // namespace neuropose::backends
