#include "scheduler/access_queue.h"

#include <algorithm>
#include <exception>
#include <limits>
#include <set>
#include <utility>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "base/thread_name.h"

namespace neuropose::scheduler {

namespace {

double Ms(absl::Duration d) { return absl::ToDoubleMilliseconds(d); }

// The end of a job that never ran.
JobEnd NotRun(absl::Status status, absl::Time admitted) {
  JobEnd end;
  end.status = std::move(status);
  end.queue_ms = Ms(absl::Now() - admitted);
  return end;
}

}  // namespace

absl::StatusOr<std::unique_ptr<AccessQueue>> AccessQueue::Create(QueueOptions options,
                                                                 std::vector<PoolConfig> pools) {
  if (pools.empty()) return absl::InvalidArgumentError("at least one backend pool is needed");
  std::set<std::string> names;
  for (const PoolConfig& pool : pools) {
    if (pool.name.empty() || pool.name == kAnyBackend) {
      return absl::InvalidArgumentError(absl::StrCat("bad pool name '", pool.name, "'"));
    }
    if (!names.insert(pool.name).second) {
      return absl::InvalidArgumentError(absl::StrCat("pool '", pool.name, "' given twice"));
    }
    if (pool.workers < 1 || pool.workers > 1024) {
      return absl::InvalidArgumentError(
          absl::StrCat("pool '", pool.name, "': workers must be in 1..1024"));
    }
  }
  if (options.max_queued < 1 || options.max_queued_per_client < 1) {
    return absl::InvalidArgumentError("max_queued and max_queued_per_client must be >= 1");
  }
  if (options.priority_levels < 1 || options.priority_levels > 16) {
    return absl::InvalidArgumentError("priority_levels must be in 1..16");
  }
  return std::unique_ptr<AccessQueue>(new AccessQueue(std::move(options), std::move(pools)));
}

AccessQueue::AccessQueue(QueueOptions options, std::vector<PoolConfig> pools)
    : options_(std::move(options)), levels_(options_.priority_levels) {
  for (PoolConfig& config : pools) {
    auto pool = std::make_unique<Pool>();
    pool->config = std::move(config);
    pools_.push_back(std::move(pool));
  }
  for (auto& pool : pools_) {
    for (int w = 0; w < pool->config.workers; ++w) {
      pool->threads.emplace_back([this, p = pool.get()] { WorkerLoop(p); });
    }
  }
  deadline_thread_ = std::thread([this] { DeadlineLoop(); });
}

AccessQueue::~AccessQueue() {
  std::vector<std::unique_ptr<Job>> leftover;
  {
    base::MutexLock lock(&mu_);
    draining_ = true;
    stopping_ = true;
    leftover = TakeAll();
  }
  work_cv_.SignalAll();
  deadline_cv_.SignalAll();
  for (auto& job : leftover) {
    job->done(NotRun(absl::UnavailableError("the daemon is shutting down"), job->admitted));
  }
  for (auto& pool : pools_) {
    for (std::thread& t : pool->threads) t.join();
  }
  deadline_thread_.join();
}

AccessQueue::Pool* AccessQueue::PoolNamed(const std::string& name) {
  for (auto& pool : pools_) {
    if (pool->config.name == name) return pool.get();
  }
  return nullptr;
}

bool AccessQueue::HasPool(const std::string& name) const {
  base::MutexLock lock(&mu_);
  for (const auto& pool : pools_) {
    if (pool->config.name == name) return true;
  }
  return false;
}

absl::Status AccessQueue::CheckSpec(const JobSpec& spec, absl::Time now) const {
  if (!spec.run) return absl::InvalidArgumentError("a job needs a run function");
  if (spec.priority < 1 || spec.priority > options_.priority_levels) {
    return absl::InvalidArgumentError(
        absl::StrCat("priority must be in 1..", options_.priority_levels, ", got ", spec.priority));
  }
  if (!(spec.weight > 0) || spec.weight > 1e6) {
    return absl::InvalidArgumentError("client weight must be in (0, 1e6]");
  }
  if (spec.deadline <= now) return absl::DeadlineExceededError("deadline passed before queueing");
  return absl::OkStatus();
}

absl::StatusOr<JobId> AccessQueue::Submit(JobSpec spec, JobCallback done) {
  const absl::Time now = absl::Now();
  if (absl::Status checked = CheckSpec(spec, now); !checked.ok()) return checked;
  auto job = std::make_unique<Job>();
  {
    base::MutexLock lock(&mu_);
    if (draining_) return absl::UnavailableError("the daemon is draining; retry elsewhere");
    if (spec.backend.empty()) spec.backend = kAnyBackend;
    if (spec.backend == kAnyBackend) {
      const bool any_pool = std::any_of(pools_.begin(), pools_.end(),
                                        [](const auto& pool) { return pool->config.serves_any; });
      if (!any_pool) return absl::UnavailableError("no backend of this daemon serves \"any\"");
    } else if (PoolNamed(spec.backend) == nullptr) {
      if (!spec.fallback_to_cpu || PoolNamed(kFallbackBackend) == nullptr) {
        return absl::UnavailableError(
            absl::StrCat("backend '", spec.backend, "' is not served by this daemon"));
      }
      job->fallback = true;
      job->fallback_reason = absl::StrCat(spec.backend, " is not served by this daemon");
    }
    if (queued_ >= options_.max_queued) {
      return absl::ResourceExhaustedError(absl::StrCat("queue full: ", queued_,
                                                       " jobs waiting (max_queued ",
                                                       options_.max_queued, "); retry later"));
    }
    int& client_queued = queued_by_client_[spec.client];
    if (client_queued >= options_.max_queued_per_client) {
      return absl::ResourceExhaustedError(
          absl::StrCat("this client has ", client_queued, " jobs waiting (max_queued_per_client ",
                       options_.max_queued_per_client, "); retry later"));
    }
    ++client_queued;
    ++queued_;
    job->id = next_id_++;
    job->spec = std::move(spec);
    job->done = std::move(done);
    job->admitted = now;
    if (Pool* pool = PoolNamed(job->fallback ? kFallbackBackend : job->spec.backend)) {
      ++pool->queued;
    }
    Level& level = levels_[job->spec.priority - 1];
    auto [it, inserted] = level.clients.try_emplace(job->spec.client);
    if (it->second.jobs.empty()) {
      // An idle client joins at the level's clock: no banked credit, no penalty.
      it->second.virtual_time = std::max(it->second.virtual_time, level.virtual_time);
    }
    const JobId id = job->id;
    it->second.jobs.push_back(std::move(job));
    work_cv_.SignalAll();
    deadline_cv_.SignalAll();
    return id;
  }
}

std::optional<JobEnd> AccessQueue::RunInlineIfIdle(JobSpec& spec) {
  const absl::Time now = absl::Now();
  if (options_.inline_max_ms <= 0 || spec.size <= 0 || !CheckSpec(spec, now).ok()) {
    return std::nullopt;
  }
  const bool any = spec.backend.empty() || spec.backend == kAnyBackend;
  Job job;
  Pool* pool = nullptr;
  {
    base::MutexLock lock(&mu_);
    if (draining_ || queued_ > 0) return std::nullopt;
    for (auto& candidate : pools_) {
      const bool named = candidate->config.name == spec.backend;
      if (!named && !(any && candidate->config.serves_any)) continue;
      const double per_size = candidate->recent_ms_per_size;
      if (candidate->computing < candidate->config.workers && per_size >= 0 &&
          per_size * spec.size <= options_.inline_max_ms) {
        pool = candidate.get();
        break;
      }
      if (named) break;
    }
    if (pool == nullptr) return std::nullopt;
    if (any) spec.backend = kAnyBackend;
    job.id = next_id_++;
    job.spec = std::move(spec);
    job.admitted = now;
    ++pool->busy;
    ++pool->computing;
    ++pool->running;
    ++running_;
    running_jobs_[job.id] = &job;
  }
  JobEnd end = RunJob(*pool, job, 1);
  end.inline_run = true;
  base::MutexLock lock(&mu_);
  CountRun(*pool, end, job.spec.size);
  --pool->running;
  running_jobs_.erase(job.id);
  --pool->busy;
  --pool->computing;
  --running_;
  idle_cv_.SignalAll();
  // Jobs that arrived meanwhile may have found every worker busy, this one's place included.
  if (queued_ > 0) work_cv_.SignalAll();
  return end;
}

void AccessQueue::CountRun(Pool& pool, const JobEnd& end, int size) {
  pool.busy_seconds += end.run_ms / 1e3;
  if (end.pool.empty()) return;
  ++pool.completed;
  if (size <= 0) return;
  const double per_size = end.run_ms / size;
  constexpr double kWeight = 0.25;  // of the newest run: a few jobs adapt it
  pool.recent_ms_per_size = pool.recent_ms_per_size < 0
                                ? per_size
                                : (1 - kWeight) * pool.recent_ms_per_size + kWeight * per_size;
}

void AccessQueue::Unqueued(const Job& job) {
  --queued_;
  auto it = queued_by_client_.find(job.spec.client);
  if (it != queued_by_client_.end() && --it->second == 0) queued_by_client_.erase(it);
  if (Pool* pool = PoolNamed(job.fallback ? kFallbackBackend : job.spec.backend)) {
    --pool->queued;
  }
}

void AccessQueue::EraseEmptyClient(Level& level, std::map<std::string, ClientQueue>::iterator it) {
  // Keep an idle client's virtual time only while it is ahead of the clock; otherwise it
  // would rejoin at the clock anyway.
  if (it->second.jobs.empty() && it->second.virtual_time <= level.virtual_time) {
    level.clients.erase(it);
  }
}

bool AccessQueue::Cancel(JobId id) {
  std::unique_ptr<Job> cancelled;
  {
    base::MutexLock lock(&mu_);
    for (Level& level : levels_) {
      for (auto it = level.clients.begin(); it != level.clients.end() && !cancelled; ++it) {
        auto& jobs = it->second.jobs;
        auto job =
            std::find_if(jobs.begin(), jobs.end(), [id](const auto& j) { return j->id == id; });
        if (job == jobs.end()) continue;
        cancelled = std::move(*job);
        jobs.erase(job);
        Unqueued(*cancelled);
        EraseEmptyClient(level, it);
        break;
      }
      if (cancelled) break;
    }
    if (cancelled) ++callbacks_in_flight_;
    if (!cancelled) {
      // Running: its solve stops at its next check and answers CANCELLED.
      if (auto running = running_jobs_.find(id); running != running_jobs_.end()) {
        running->second->cancelled.store(true);
      }
    }
  }
  if (!cancelled) return false;
  cancelled->done(NotRun(absl::CancelledError("cancelled while queued"), cancelled->admitted));
  CallbackReturned();
  return true;
}

bool AccessQueue::MayRun(const Pool& pool, const Job& job) const {
  const std::string& name = pool.config.name;
  if (job.fallback) return name == kFallbackBackend;
  if (job.spec.backend == name) return true;
  if (job.spec.backend == kAnyBackend) return pool.config.serves_any;
  if (name == kFallbackBackend && job.spec.fallback_to_cpu) {
    for (const auto& other : pools_) {
      if (other->config.name == job.spec.backend) return other->busy >= other->config.workers;
    }
  }
  return false;
}

int AccessQueue::CapacityFor(const Pool& pool, const Job& job) const {
  if (!pool.config.jobs_per_worker || job.spec.size <= 0) return 1;
  return std::max(1, pool.config.jobs_per_worker(job.spec));
}

std::unique_ptr<AccessQueue::Job> AccessQueue::TakeNext(Pool& pool, int min_capacity) {
  for (Level& level : levels_) {
    auto best = level.clients.end();
    std::deque<std::unique_ptr<Job>>::iterator best_job;
    for (auto it = level.clients.begin(); it != level.clients.end();) {
      // Idle clients the clock has passed would rejoin at the clock anyway: forget them, so
      // that one-off identities (peer addresses) do not pile up.
      if (it->second.jobs.empty() && it->second.virtual_time <= level.virtual_time) {
        it = level.clients.erase(it);
        continue;
      }
      if (best != level.clients.end() && it->second.virtual_time >= best->second.virtual_time) {
        ++it;
        continue;
      }
      // A loop, not find_if: the lock analysis does not follow mu_ into a lambda.
      auto& jobs = it->second.jobs;
      auto job = jobs.begin();
      while (job != jobs.end() &&
             !(MayRun(pool, **job) &&
               (min_capacity <= 1 || CapacityFor(pool, **job) >= min_capacity))) {
        ++job;
      }
      if (job != jobs.end()) {
        best = it;
        best_job = job;
      }
      ++it;
    }
    if (best == level.clients.end()) continue;
    std::unique_ptr<Job> job = std::move(*best_job);
    best->second.jobs.erase(best_job);
    // The clock only moves forward: pools serve different clients, and a pool that takes a
    // lagging client's job must not pull the clock back for everyone.
    level.virtual_time = std::max(level.virtual_time, best->second.virtual_time);
    best->second.virtual_time += 1.0 / job->spec.weight;
    if (!job->fallback && job->spec.backend != pool.config.name &&
        job->spec.backend != kAnyBackend) {
      job->fallback = true;
      job->fallback_reason = absl::StrCat(job->spec.backend, " saturated: all its workers busy");
      // Counted against its own pool while queued.
      if (Pool* own = PoolNamed(job->spec.backend)) --own->queued;
      ++pool.queued;
    }
    Unqueued(*job);
    EraseEmptyClient(level, best);
    return job;
  }
  return nullptr;
}

std::vector<std::unique_ptr<AccessQueue::Job>> AccessQueue::TakeExpired(absl::Time now) {
  std::vector<std::unique_ptr<Job>> expired;
  for (Level& level : levels_) {
    for (auto it = level.clients.begin(); it != level.clients.end();) {
      auto& jobs = it->second.jobs;
      for (auto job = jobs.begin(); job != jobs.end();) {
        if ((*job)->spec.deadline <= now) {
          Unqueued(**job);
          expired.push_back(std::move(*job));
          job = jobs.erase(job);
        } else {
          ++job;
        }
      }
      auto next = std::next(it);
      EraseEmptyClient(level, it);
      it = next;
    }
  }
  return expired;
}

std::vector<std::unique_ptr<AccessQueue::Job>> AccessQueue::TakeAll() {
  return TakeExpired(absl::InfiniteFuture());
}

void AccessQueue::DeadlineLoop() {
  base::NameThisThread("np-deadlines");
  mu_.Lock();
  while (!stopping_) {
    absl::Time earliest = absl::InfiniteFuture();
    for (const Level& level : levels_) {
      for (const auto& [client, queue] : level.clients) {
        for (const auto& job : queue.jobs) earliest = std::min(earliest, job->spec.deadline);
      }
    }
    if (earliest == absl::InfiniteFuture()) {
      deadline_cv_.Wait(&mu_);
      continue;
    }
    if (absl::Now() < earliest) {
      deadline_cv_.WaitWithDeadline(&mu_, earliest);
      continue;
    }
    std::vector<std::unique_ptr<Job>> expired = TakeExpired(absl::Now());
    callbacks_in_flight_ += static_cast<int>(expired.size());
    mu_.Unlock();
    for (auto& job : expired) {
      job->done(NotRun(
          absl::DeadlineExceededError("deadline passed while queued; the job was not started"),
          job->admitted));
      CallbackReturned();
    }
    mu_.Lock();
  }
  mu_.Unlock();
}

void LowerThisThreadToWorkerPriority() {
  constexpr int kWorkerNice = 5;
  (void)::setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), kWorkerNice);
}

void AccessQueue::WorkerLoop(Pool* pool) {
  // Workers compute for seconds at a time; the RPC threads that admit work and answer health
  // checks need milliseconds. A lower priority for workers keeps those answers prompt when the
  // workers saturate the cores (measured: health p100 544 -> see docs/results.md).
  LowerThisThreadToWorkerPriority();
  base::NameThisThread("np-w-" + pool->config.name);
  mu_.Lock();
  while (true) {
    std::vector<std::unique_ptr<Job>> batch;
    while (!stopping_) {
      // An inline run may hold this worker's place (RunInlineIfIdle).
      if (pool->busy < pool->config.workers) {
        if (std::unique_ptr<Job> job = TakeNext(*pool)) {
          batch.push_back(std::move(job));
          break;
        }
      }
      work_cv_.Wait(&mu_);
    }
    if (batch.empty()) {  // stopping
      mu_.Unlock();
      return;
    }
    // Pack what is queued and fits beside it: every job's own capacity bounds the batch.
    // Only the pool's last free worker packs: with others idle, jobs are better spread.
    int capacity = pool->busy + 1 >= pool->config.workers ? CapacityFor(*pool, *batch.front()) : 1;
    while (static_cast<int>(batch.size()) < capacity) {
      std::unique_ptr<Job> more = TakeNext(*pool, static_cast<int>(batch.size()) + 1);
      if (!more) break;
      capacity = std::min(capacity, CapacityFor(*pool, *more));
      batch.push_back(std::move(more));
    }
    ++pool->busy;
    ++pool->computing;
    pool->running += static_cast<int>(batch.size());
    for (const std::unique_ptr<Job>& job : batch) running_jobs_[job->id] = job.get();
    running_ += static_cast<int>(batch.size());
    // A pool that just became saturated makes its fallback jobs eligible for cpu.
    if (pool->busy == pool->config.workers) work_cv_.SignalAll();
    mu_.Unlock();
    // The emulation runs the packed jobs one after another; on the chip they would run side by
    // side on disjoint cores (their chip figures say so).
    const int packed = static_cast<int>(batch.size());
    for (size_t i = 0; i < batch.size(); ++i) {
      std::unique_ptr<Job>& job = batch[i];
      JobEnd end;
      if (absl::Now() >= job->spec.deadline) {
        end = NotRun(absl::DeadlineExceededError("deadline passed while queued; not started"),
                     job->admitted);
      } else {
        end = RunJob(*pool, *job, packed);
      }
      // Counted before the caller hears of it, so a result in hand is always in the figures
      // (and a job answered is no longer running, though its worker may still be busy).
      {
        base::MutexLock stats(&mu_);
        CountRun(*pool, end, job->spec.size);
        --pool->running;
        running_jobs_.erase(job->id);
        if (i + 1 == batch.size()) --pool->computing;  // from here it only calls back
      }
      job->done(std::move(end));
      job.reset();
    }
    mu_.Lock();
    --pool->busy;
    running_ -= packed;
    idle_cv_.SignalAll();
    // A busy pool freeing up can make fallback jobs ineligible and others eligible.
    work_cv_.SignalAll();
  }
}

JobEnd AccessQueue::RunJob(Pool& pool, Job& job, int jobs_on_worker) {
  JobEnd end;
  end.jobs_on_worker = jobs_on_worker;
  end.pool = pool.config.name;
  end.requested_backend = job.spec.backend;
  end.fallback = job.fallback;
  end.fallback_reason = job.fallback_reason;
  const absl::Time start = absl::Now();
  end.queue_ms = Ms(start - job.admitted);
  const RunContext context{.pool = pool.config.name,
                           .jobs_on_worker = jobs_on_worker,
                           .deadline = job.spec.deadline,
                           .cancelled = &job.cancelled};
  // A job that throws fails itself, not the worker: the daemon goes on serving.
  try {
    job.spec.run(context);
  } catch (const std::exception& e) {
    end.status = absl::InternalError(
        absl::StrCat("the job failed on pool ", pool.config.name, ": ", e.what()));
  } catch (...) {
    end.status = absl::InternalError(absl::StrCat("the job failed on pool ", pool.config.name));
  }
  end.run_ms = Ms(absl::Now() - start);
  return end;
}

void AccessQueue::CallbackReturned() {
  base::MutexLock lock(&mu_);
  --callbacks_in_flight_;
  idle_cv_.SignalAll();
}

void AccessQueue::StopAdmitting() {
  base::MutexLock lock(&mu_);
  draining_ = true;
}

int AccessQueue::Drain(absl::Time deadline) {
  std::vector<std::unique_ptr<Job>> leftover;
  {
    base::MutexLock lock(&mu_);
    draining_ = true;
    while (!(queued_ == 0 && running_ == 0 && callbacks_in_flight_ == 0)) {
      if (idle_cv_.WaitWithDeadline(&mu_, deadline)) break;  // timed out
    }
    leftover = TakeAll();
  }
  for (auto& job : leftover) {
    job->done(NotRun(
        absl::UnavailableError("the daemon shut down before this job could start; retry elsewhere"),
        job->admitted));
  }
  // Wait for the jobs that were running to report (bounded by one solve each), and for
  // callbacks of withdrawn or expired jobs still being delivered.
  base::MutexLock lock(&mu_);
  while (!(running_ == 0 && callbacks_in_flight_ == 0)) idle_cv_.Wait(&mu_);
  return static_cast<int>(leftover.size());
}

std::vector<PoolState> AccessQueue::Pools() const {
  base::MutexLock lock(&mu_);
  std::vector<PoolState> states;
  for (const auto& pool : pools_) {
    states.push_back(PoolState{.name = pool->config.name,
                               .kind = pool->config.kind,
                               .settings = pool->config.settings,
                               .capacity = pool->config.workers,
                               .busy = std::min(pool->busy, pool->config.workers),
                               .running = pool->running,
                               .queued = pool->queued,
                               .draining = draining_,
                               .busy_seconds = pool->busy_seconds,
                               .completed = pool->completed});
  }
  return states;
}

int AccessQueue::queued() const {
  base::MutexLock lock(&mu_);
  return queued_;
}

}  // namespace neuropose::scheduler
