#include "server/solve_jobs.h"

#include "absl/strings/str_cat.h"

namespace neuropose::server {

// Shared by the job's run function and its callback: the queue calls them one after the other
// on the same worker thread, or only the callback (a job that never ran).
struct SolveJobState {
  backends::SolveJob job;
  backends::SolveJobResult solved;
};

namespace {

JobOutcome OutcomeOf(SolveJobState& state, scheduler::JobEnd end) {
  JobOutcome outcome;
  outcome.result = end.status.ok() ? std::move(state.solved.result)
                                   : absl::StatusOr<backends::SolveResult>(end.status);
  outcome.energy = std::move(state.solved.energy);
  if (end.status.ok()) outcome.track = state.solved.track;
  outcome.pool = std::move(end.pool);
  outcome.requested_backend = std::move(end.requested_backend);
  outcome.fallback = end.fallback;
  outcome.fallback_reason = std::move(end.fallback_reason);
  outcome.queue_ms = end.queue_ms;
  outcome.compute_ms = end.run_ms;
  outcome.jobs_on_worker = end.jobs_on_worker;
  outcome.inline_run = end.inline_run;
  return outcome;
}

}  // namespace

void SolveJobs::Prepare(scheduler::JobSpec& spec, std::shared_ptr<SolveJobState> state) const {
  spec.size = state->job.front_stage ? 0 : static_cast<int>(state->job.problem.points2d.size());
  spec.run = [backends = backends_, power = power_, state](const scheduler::RunContext& context) {
    const auto backend = backends->find(BackendKey(context.pool, state->job.network));
    if (backend == backends->end()) {
      // Admission lets a network through only to pools that run one; a classical pool reached
      // by fallback or "any" never is one.
      state->solved.result = absl::InvalidArgumentError(absl::StrCat(
          "options.network: pool '", context.pool, "' has no '", state->job.network, "' network"));
      return;
    }
    state->solved =
        backends::RunSolveJob(*backend->second, context.pool, state->job,
                              neuropnp::StopCondition(context.deadline, context.cancelled),
                              context.jobs_on_worker, power);
  };
}

absl::StatusOr<scheduler::JobId> SolveJobs::Submit(scheduler::AccessQueue& queue,
                                                   scheduler::JobSpec spec, backends::SolveJob job,
                                                   SolveCallback done) const {
  auto state = std::make_shared<SolveJobState>();
  state->job = std::move(job);
  Prepare(spec, state);
  return queue.Submit(std::move(spec), [state, done = std::move(done)](scheduler::JobEnd end) {
    done(OutcomeOf(*state, std::move(end)));
  });
}

std::optional<JobOutcome> SolveJobs::RunInlineIfIdle(scheduler::AccessQueue& queue,
                                                     scheduler::JobSpec& spec,
                                                     backends::SolveJob& job) const {
  auto state = std::make_shared<SolveJobState>();
  state->job = std::move(job);
  Prepare(spec, state);
  std::optional<scheduler::JobEnd> end = queue.RunInlineIfIdle(spec);
  if (!end) {
    spec.run = nullptr;  // it holds `state`
    job = std::move(state->job);
    return std::nullopt;
  }
  return OutcomeOf(*state, *std::move(end));
}

}  // namespace neuropose::server
