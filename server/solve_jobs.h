// The daemon's solves as access-queue jobs: the queue (scheduler/) decides when and on which
// pool; the job's run function looks the pool's backend up here and runs the solve
// (backends/solve_job.h) on the worker that took it.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "backends/solve_job.h"
#include "cost/figures.h"
#include "scheduler/access_queue.h"

namespace neuropose::server {

// What a solve job ended with: the solve's result and energy, and the queue's account of it.
struct JobOutcome {
  absl::StatusOr<backends::SolveResult> result = absl::UnknownError("the job did not run");
  std::string pool;               // the pool that ran it; empty when it never ran
  std::string requested_backend;  // what the job named ("any" included)
  bool fallback = false;
  std::string fallback_reason;
  double queue_ms = 0;
  double compute_ms = 0;  // the front stage's and the solve's
  cost::Energy energy;
  // Jobs the worker took together (packed onto one emulated chip); 1 when alone.
  int jobs_on_worker = 1;
  bool inline_run = false;  // run on the caller's thread (AccessQueue::RunInlineIfIdle)
  // A tracked frame's state (backends::SolveJobResult::track); unset when the job never ran.
  std::optional<tracking::TrackState> track;
};

using SolveCallback = std::function<void(JobOutcome)>;

struct SolveJobState;

class SolveJobs {
 public:
  // The backend of each pool, by BackendKey(pool, network): the pool's own under its name, and
  // for a NeuroPnP pool one per network a request may name.
  using Backends = std::map<std::string, std::shared_ptr<const backends::PoseBackend>>;
  static std::string BackendKey(const std::string& pool, const std::string& network) {
    return network.empty() ? pool : pool + "/" + network;
  }
  SolveJobs(Backends backends, backends::HostCpuPower power)
      : backends_(std::make_shared<const Backends>(std::move(backends))),
        power_(std::move(power)) {}

  // Queues `job` under `spec` (whose run function and size this sets) on `queue`, whose pools
  // must be among the backends here. `done` is called exactly once iff this returns a JobId,
  // as AccessQueue::Submit promises. Jobs with a front stage are never packed with others.
  absl::StatusOr<scheduler::JobId> Submit(scheduler::AccessQueue& queue, scheduler::JobSpec spec,
                                          backends::SolveJob job, SolveCallback done) const;
  // Runs `job` on the caller's thread when the queue allows it (AccessQueue::RunInlineIfIdle).
  // nullopt leaves `spec` and `job` as they were, for Submit.
  std::optional<JobOutcome> RunInlineIfIdle(scheduler::AccessQueue& queue, scheduler::JobSpec& spec,
                                            backends::SolveJob& job) const;

  const backends::HostCpuPower& power() const { return power_; }

 private:
  // Sets spec's size and run function, which solves into `state`.
  void Prepare(scheduler::JobSpec& spec, std::shared_ptr<SolveJobState> state) const;

  // Shared with every queued job, which may outlive this.
  std::shared_ptr<const Backends> backends_;
  backends::HostCpuPower power_;
};

}  // namespace neuropose::server
