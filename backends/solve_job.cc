#include "backends/solve_job.h"

#include <exception>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "backends/host_meters.h"
#include "backends/tracked_solve.h"
#include "base/status_macros.h"

namespace neuropose::backends {
namespace {

// The stage, then the solve; `front_energy` and `front_cpu_seconds` say what the stage's
// modeled energy took out of the thread's CPU time.
absl::StatusOr<SolveResult> StageThenSolve(const PoseBackend& backend, const std::string& pool,
                                           SolveJob& job, const neuropnp::StopCondition& stop,
                                           std::optional<cost::Energy>& front_energy,
                                           double& front_cpu_seconds,
                                           std::optional<tracking::TrackState>& track) {
  if (job.front_stage) {
    const double cpu_start = ThreadCpuSeconds();
    absl::StatusOr<FrontStageResult> front = job.front_stage(pool);
    if (!front.ok()) {
      // No landmarks (an empty or unfamiliar stack): the object was not seen in this frame.
      if (job.tracker) track = job.tracker->Missed(job.t_us);
      return front.status();
    }
    job.problem = std::move(front->problem);
    front_energy = std::move(front->modeled_energy);
    if (front_energy) front_cpu_seconds = ThreadCpuSeconds() - cpu_start;
  }
  if (!job.tracker) return backend.SolveUntil(job.problem, job.seed, stop);
  TrackedSolve tracked = SolveTracked(backend, *job.tracker, job.problem, job.seed, job.t_us, stop);
  track = tracked.state;
  return std::move(tracked.result);
}

}  // namespace

SolveJobResult RunSolveJob(const PoseBackend& backend, const std::string& pool, SolveJob& job,
                           const neuropnp::StopCondition& stop, int jobs_on_worker,
                           const HostCpuPower& power) {
  SolveJobResult out;
  const double cpu_start = ThreadCpuSeconds();
  double front_cpu_seconds = 0;
  std::optional<cost::Energy> front_energy;
  // A backend that throws fails its job, not the worker: the daemon goes on serving.
  try {
    out.result =
        StageThenSolve(backend, pool, job, stop, front_energy, front_cpu_seconds, out.track);
  } catch (const std::exception& e) {
    out.result = absl::InternalError(absl::StrCat("the ", pool, " backend failed: ", e.what()));
  } catch (...) {
    out.result = absl::InternalError(absl::StrCat("the ", pool, " backend failed"));
  }
  if (job.tracker && !out.track) out.track = tracking::TrackState::kLost;
  const double cpu_seconds = ThreadCpuSeconds() - cpu_start - front_cpu_seconds;
  if (out.result.ok() && out.result->chip) {
    cost::ChipFigures& chip = *out.result->chip;
    // Jobs packed on one chip share its static power: each pays its share over its own run.
    chip.jobs_on_chip = jobs_on_worker;
    chip.static_energy_j /= jobs_on_worker;
    out.energy = cost::Energy{
        .joules = chip.dynamic_energy_j + chip.static_energy_j,
        .source = "modeled",
        .detail = absl::StrCat("chip dynamic + static energy (static power shared by ",
                               jobs_on_worker, " job(s) on the chip), profile ", chip.profile)};
  } else {
    out.energy = cost::Energy{
        .joules = cpu_seconds * power.watts_per_core,
        .source = "modeled",
        .detail = absl::StrFormat("worker thread CPU time %.3f ms x %.1f W per core (%s)",
                                  cpu_seconds * 1e3, power.watts_per_core, power.source)};
  }
  // Both parts are modeled (a front stage only hands over modeled energy), so the sum is too.
  if (front_energy) {
    out.energy.joules += front_energy->joules;
    absl::StrAppend(&out.energy.detail, "; plus the front stage: ", front_energy->detail);
  }
  return out;
}

}  // namespace neuropose::backends
