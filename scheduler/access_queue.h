// The shared access queue: every job the daemon accepts waits here for a worker of a backend
// pool (a cpu thread, an emulated Loihi 2 chip, ...). It knows jobs, pools, priorities, fair
// share, deadlines and cancellation, and nothing of what a job does: each job brings its own
// run function, called on the worker that takes it (as Triton's schedulers take a run
// function and never see the model). Independent of gRPC and of the backends, so that it can
// be tested and reused on its own; server/solve_jobs.h makes the daemon's solves into jobs.
//
// Order of service, for a free worker of pool P:
//   1. Only jobs P may run: those naming P, those naming "any" when P is an "any" pool, and,
//      when P is "cpu", fallback-allowed jobs whose own pool has no free worker.
//   2. The most urgent priority level first (level 1 before level 2, ...).
//   3. Within a level, weighted fair share between client identities (start-time fair
//      queueing: each client carries a virtual time that advances by 1/weight per job started,
//      and a client that was idle joins at the level's current virtual time, so it can neither
//      bank credit nor be starved by a flooding client).
//   4. Within a client, first in first out.
// Invariants: every job Submit accepted gets its callback called exactly once: after its run
// function returned (status OK, or INTERNAL if it threw), or without its run function ever
// being called (DEADLINE_EXCEEDED, CANCELLED or, at shutdown, UNAVAILABLE); a job whose
// deadline passed is never started; run functions and callbacks run on no lock of the
// queue's, so they may call back into it.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "base/mutex.h"

namespace neuropose::scheduler {

inline constexpr char kAnyBackend[] = "any";
inline constexpr char kFallbackBackend[] = "cpu";
// Gives the calling thread the workers' niceness (5, against 0 for the daemon's RPC threads):
// for threads that compute for a while, so that the RPC threads' answers stay prompt. Linux's
// nice is per thread; failing to set it only loses that preference.
void LowerThisThreadToWorkerPriority();

struct JobSpec;

struct PoolConfig {
  std::string name;        // the backend's registry name, used in requests and metrics
  std::string kind;        // e.g. "neuropnp-cpu"; reported only
  std::string settings;    // the solver settings in words; reported only
  int workers = 1;         // jobs run at once (threads, or emulated chips)
  bool serves_any = true;  // takes requests for "any"
  // How many jobs like this one a worker holds at once (an emulated Loihi 2 chip holds several
  // small networks on disjoint cores), from the job's size; null means one. A free worker
  // packs, from what is already queued, as many as all of the packed jobs allow; it never
  // waits for more. Jobs of size 0 are never packed.
  std::function<int(const JobSpec&)> jobs_per_worker;
};

struct QueueOptions {
  int max_queued = 256;            // jobs waiting, all clients together
  int max_queued_per_client = 64;  // jobs waiting of one client identity
  int priority_levels = 3;         // levels 1..priority_levels
  // RunInlineIfIdle runs a job on the caller's thread only when its pool's recent jobs predict
  // at most this long for it (their run time per unit of JobSpec::size, times its size); 0
  // turns inline runs off. A hand-off to a worker and the answer from its thread cost about
  // 0.05 ms on the reference machine (docs/results.md), a twentieth of a classical solve.
  double inline_max_ms = 2;
};

// What a worker tells the job it runs.
struct RunContext {
  std::string pool;  // the pool whose worker runs it
  // Jobs the worker took together (packed onto one emulated chip); 1 when alone.
  int jobs_on_worker = 1;
  // The job's deadline, and a flag Cancel sets while it runs: work that checks them at bounded
  // intervals stops in time and releases its worker.
  absl::Time deadline = absl::InfiniteFuture();
  const std::atomic<bool>* cancelled = nullptr;
};

// The job's work, on the worker that took it. It reports its own result (through what it
// captured); the queue only learns that it returned, or what it threw.
using RunFunction = std::function<void(const RunContext&)>;

struct JobSpec {
  std::string backend = kAnyBackend;  // a pool name or "any"
  int priority = 1;                   // 1 .. priority_levels
  std::string client;                 // fair-share identity
  double weight = 1;                  // the client's share, > 0
  absl::Time deadline = absl::InfiniteFuture();
  bool fallback_to_cpu = false;
  // What PoolConfig::jobs_per_worker reads (for a solve: its correspondences); 0: never packed.
  int size = 0;
  RunFunction run;  // required
};

// How the queue ended a job.
struct JobEnd {
  // OK when the run function returned; INTERNAL when it threw; otherwise why it never ran.
  absl::Status status;
  std::string pool;               // the pool that ran it; empty when it never ran
  std::string requested_backend;  // what the job named ("any" included)
  bool fallback = false;
  std::string fallback_reason;
  double queue_ms = 0;
  double run_ms = 0;  // the run function's wall time
  int jobs_on_worker = 1;
  bool inline_run = false;  // run by RunInlineIfIdle on the caller's thread
};

using JobCallback = std::function<void(JobEnd)>;
using JobId = uint64_t;

struct PoolState {
  std::string name;
  std::string kind;
  std::string settings;
  int capacity = 0;
  // Workers running a batch; an inline run takes a worker's place (one that is only answering
  // its caller may still be finishing beside it: never counted above capacity).
  int busy = 0;
  int running = 0;  // jobs taken by a worker whose caller has not yet been answered
  int queued = 0;   // jobs waiting that name this pool
  bool draining = false;
  double busy_seconds = 0;  // cumulative worker-seconds spent running jobs
  int64_t completed = 0;    // jobs run (started and finished), whatever their status
};

class AccessQueue {
 public:
  // INVALID_ARGUMENT for an empty pool list, duplicate names, a pool without a backend or
  // workers < 1, or bad options.
  static absl::StatusOr<std::unique_ptr<AccessQueue>> Create(QueueOptions options,
                                                             std::vector<PoolConfig> pools);
  // Fails what is still queued with UNAVAILABLE and joins the workers after their current job.
  ~AccessQueue();

  AccessQueue(const AccessQueue&) = delete;
  AccessQueue& operator=(const AccessQueue&) = delete;

  // Admits a job, or says at once why not: INVALID_ARGUMENT (bad priority or weight, no run
  // function), RESOURCE_EXHAUSTED (queue or the client's share of it full), DEADLINE_EXCEEDED
  // (deadline already passed), UNAVAILABLE (draining, or a backend this queue has no pool for,
  // unless fallback_to_cpu sends it to cpu). `done` is called exactly once iff this returns a
  // JobId.
  absl::StatusOr<JobId> Submit(JobSpec spec, JobCallback done) ABSL_LOCKS_EXCLUDED(mu_);

  // Runs a job on the calling thread instead of a worker's, when that takes nothing from anyone:
  // Submit would admit it, no job of any client waits, a worker of its pool is free or only
  // calling back (the call takes that worker's place while it runs), and the pool's recent jobs
  // predict at most options().inline_max_ms for one of its size (jobs of size 0, e.g. a solve
  // with a front stage, never run here). Returns how it ended, or nullopt with `spec`
  // untouched: the caller then Submits it. While it runs it counts as a job running on its pool
  // (Pools(), Drain wait for it), until it returns, before its caller is answered; fallback
  // jobs never run here. The caller must hold no lock that the run function takes.
  std::optional<JobEnd> RunInlineIfIdle(JobSpec& spec) ABSL_LOCKS_EXCLUDED(mu_);

  // Withdraws a waiting job; its callback gets CANCELLED. False when it already started or
  // ended (its callback then comes, or came, from the worker); a running job is asked to stop
  // (RunContext::cancelled), and work that checks it stops at its next check.
  bool Cancel(JobId id) ABSL_LOCKS_EXCLUDED(mu_);

  // From now on Submit answers UNAVAILABLE; queued and running jobs go on.
  void StopAdmitting() ABSL_LOCKS_EXCLUDED(mu_);

  // Stops admitting (UNAVAILABLE) and waits until nothing is queued or running, or until
  // `deadline`; then fails what is still queued with UNAVAILABLE. Running jobs finish on their
  // own. Returns the number of queued jobs it failed.
  int Drain(absl::Time deadline) ABSL_LOCKS_EXCLUDED(mu_);

  std::vector<PoolState> Pools() const;
  int queued() const;
  const QueueOptions& options() const { return options_; }
  bool HasPool(const std::string& name) const;

 private:
  struct Job {
    JobId id = 0;
    JobSpec spec;
    JobCallback done;
    absl::Time admitted;
    bool fallback = false;  // routed to cpu at admission
    std::string fallback_reason;
    // Set by Cancel while the job runs: its solve stops at the next check.
    std::atomic<bool> cancelled{false};
  };
  struct ClientQueue {
    std::deque<std::unique_ptr<Job>> jobs;
    double virtual_time = 0;
  };
  struct Level {
    std::map<std::string, ClientQueue> clients;
    double virtual_time = 0;  // start tag of the last job started at this level
  };
  // A pool's counters are guarded by the queue's mu_ (its config and threads are fixed).
  struct Pool {
    PoolConfig config;
    int busy = 0;
    // Workers (and inline runs) whose jobs still run: busy less those only calling back, whose
    // place an inline run may take.
    int computing = 0;
    int running = 0;  // PoolState::running
    int queued = 0;
    double busy_seconds = 0;
    int64_t completed = 0;
    // A moving average of its jobs' run time per unit of size, over the jobs with a size, which
    // RunInlineIfIdle reads; < 0 until one ran.
    double recent_ms_per_size = -1;
    std::vector<std::thread> threads;
  };

  AccessQueue(QueueOptions options, std::vector<PoolConfig> pools);
  // Submit's checks of the spec alone (no lock needed).
  absl::Status CheckSpec(const JobSpec& spec, absl::Time now) const;
  // A job's bookkeeping on its pool after it ran, on a worker or inline.
  void CountRun(Pool& pool, const JobEnd& end, int size) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void WorkerLoop(Pool* pool) ABSL_LOCKS_EXCLUDED(mu_);
  void DeadlineLoop() ABSL_LOCKS_EXCLUDED(mu_);
  // The next job pool may run, removed from the queue, or null. With min_capacity > 1, only a
  // job of which the pool holds at least that many at once.
  std::unique_ptr<Job> TakeNext(Pool& pool, int min_capacity = 1)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  int CapacityFor(const Pool& pool, const Job& job) const;
  bool MayRun(const Pool& pool, const Job& job) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EraseEmptyClient(Level& level, std::map<std::string, ClientQueue>::iterator it)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  Pool* PoolNamed(const std::string& name) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Removes queued jobs whose deadline is at or before now; returns them.
  std::vector<std::unique_ptr<Job>> TakeExpired(absl::Time now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  std::vector<std::unique_ptr<Job>> TakeAll() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Bookkeeping when a job leaves the queue.
  void Unqueued(const Job& job) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  JobEnd RunJob(Pool& pool, Job& job, int jobs_on_worker) ABSL_LOCKS_EXCLUDED(mu_);
  void CallbackReturned() ABSL_LOCKS_EXCLUDED(mu_);

  const QueueOptions options_;
  mutable base::Mutex mu_;
  base::CondVar work_cv_;                     // a job arrived or the queue stops
  base::CondVar deadline_cv_;                 // a new earliest deadline or the queue stops
  base::CondVar idle_cv_;                     // a job left the system
  std::vector<std::unique_ptr<Pool>> pools_;  // fixed after construction
  std::vector<Level> levels_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, int> queued_by_client_ ABSL_GUARDED_BY(mu_);
  // Taken by a worker and not yet answered.
  std::map<JobId, Job*> running_jobs_ ABSL_GUARDED_BY(mu_);
  int queued_ ABSL_GUARDED_BY(mu_) = 0;
  int running_ ABSL_GUARDED_BY(mu_) = 0;
  // Callbacks of jobs that left the queue without running.
  int callbacks_in_flight_ ABSL_GUARDED_BY(mu_) = 0;
  JobId next_id_ ABSL_GUARDED_BY(mu_) = 1;
  bool draining_ ABSL_GUARDED_BY(mu_) = false;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::thread deadline_thread_;
};

}  // namespace neuropose::scheduler
