// A solve as a worker runs it: an optional front stage that produces the problem (SPose on an
// event stack), then the pool's backend, then the energy the job cost. The access queue
// (scheduler/) decides when and where; this says what the work is and what it cost.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "backends/host_meters.h"
#include "cost/figures.h"
#include "geometry/types.h"
#include "neuropnp/stop_condition.h"
#include "tracking/pose_tracker.h"

namespace neuropose::backends {

// A stage a worker runs before the PnP solve when the job's problem comes out of an earlier
// network. It is given the pool's name (so it can run on the same kind of backend) and returns
// the problem to solve; its error ends the job with that status.
struct FrontStageResult {
  geometry::PnPProblem problem;
  // Set when the stage's energy is modeled (a chip): added to the job's, and the stage's CPU
  // time is left out of the job's CPU energy. Unset: its CPU time counts with the solve's.
  std::optional<cost::Energy> modeled_energy;
};
using FrontStage = std::function<absl::StatusOr<FrontStageResult>(const std::string& pool)>;

struct SolveJob {
  geometry::PnPProblem problem;  // solved as it is, unless front_stage supplies it
  uint64_t seed = 0;
  // The NeuroPnP network the request asked for: "" (the pool's own), "paper" or "v2".
  std::string network;
  FrontStage front_stage;  // null: none
  // A tracked frame: solved from the tracker's prediction for t_us when it has one
  // (PoseBackend::SolveFromGuess), and the tracker updated with the outcome. Null: untracked.
  std::shared_ptr<tracking::PoseTracker> tracker;
  std::optional<int64_t> t_us;  // the frame's time; nullopt: the stream sends none
};

struct SolveJobResult {
  absl::StatusOr<SolveResult> result = absl::UnknownError("the job did not run");
  cost::Energy energy;
  std::optional<tracking::TrackState> track;  // set for a tracked frame
};

// Runs `job` on the calling thread with `backend`, the backend of pool `pool`, until `stop`
// says to give up. `jobs_on_worker` jobs packed on one chip share its static power. A stage
// or backend that throws fails the job with INTERNAL naming the pool.
SolveJobResult RunSolveJob(const PoseBackend& backend, const std::string& pool, SolveJob& job,
                           const neuropnp::StopCondition& stop, int jobs_on_worker,
                           const HostCpuPower& power);

}  // namespace neuropose::backends
