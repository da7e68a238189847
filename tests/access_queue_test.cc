// The shared access queue on its own: order of service, bounds, deadlines, cancellation,
// fallback and drain, with jobs whose work the test releases one by one.
#include "scheduler/access_queue.h"

#include <atomic>
#include <condition_variable>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "absl/time/clock.h"

namespace neuropose::scheduler {
namespace {

// The work of a pool's jobs: records which jobs ran, in order, and blocks each until the test
// opens the gate for it.
class GatedPool {
 public:
  void Run(const std::string& id) {
    std::unique_lock lock(mu_);
    started_.push_back(id);
    started_cv_.notify_all();
    gate_cv_.wait(lock, [&] { return permits_ > 0; });
    --permits_;
  }

  void Release(int n = 1) {
    std::lock_guard lock(mu_);
    permits_ += n;
    gate_cv_.notify_all();
  }
  void ReleaseAll() { Release(1 << 20); }
  // Waits until `n` jobs have started.
  void AwaitStarted(size_t n) {
    std::unique_lock lock(mu_);
    ASSERT_TRUE(
        started_cv_.wait_for(lock, std::chrono::seconds(10), [&] { return started_.size() >= n; }))
        << "only " << started_.size() << " of " << n << " jobs started";
  }
  std::vector<std::string> started() const {
    std::lock_guard lock(mu_);
    return started_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable gate_cv_;
  std::condition_variable started_cv_;
  int permits_ = 0;
  std::vector<std::string> started_;
};

// The gate of each pool, by name.
using Gates = std::map<std::string, std::shared_ptr<GatedPool>>;

// `spec` as job `id`: it runs on the gate of whichever pool takes it.
JobSpec Work(JobSpec spec, const std::string& id, std::shared_ptr<const Gates> gates) {
  spec.run = [id, gates = std::move(gates)](const RunContext& context) {
    gates->at(context.pool)->Run(id);
  };
  return spec;
}

// Collects every callback; checks that each job reports exactly once.
class Outcomes {
 public:
  JobCallback For(const std::string& id) {
    return [this, id](JobEnd end) {
      std::lock_guard lock(mu_);
      EXPECT_FALSE(ends_.contains(id)) << id << " reported twice";
      ends_.emplace(id, std::move(end));
      cv_.notify_all();
    };
  }
  void AwaitCount(size_t n) {
    std::unique_lock lock(mu_);
    ASSERT_TRUE(cv_.wait_for(lock, std::chrono::seconds(10), [&] { return ends_.size() >= n; }))
        << ends_.size() << " of " << n << " outcomes";
  }
  absl::StatusCode Code(const std::string& id) {
    std::lock_guard lock(mu_);
    auto it = ends_.find(id);
    return it == ends_.end() ? absl::StatusCode::kUnknown : it->second.status.code();
  }
  JobEnd Get(const std::string& id) {
    std::lock_guard lock(mu_);
    return ends_.at(id);
  }
  size_t size() {
    std::lock_guard lock(mu_);
    return ends_.size();
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, JobEnd> ends_;
};

QueueOptions Limits(int max_queued, int max_queued_per_client) {
  QueueOptions options;
  options.max_queued = max_queued;
  options.max_queued_per_client = max_queued_per_client;
  return options;
}

PoolConfig Pool(const std::string& name, int workers) {
  PoolConfig pool;
  pool.name = name;
  pool.kind = "test";
  pool.workers = workers;
  return pool;
}

JobSpec Spec(const std::string& backend, const std::string& client, int priority = 1) {
  JobSpec spec;
  spec.backend = backend;
  spec.client = client;
  spec.priority = priority;
  spec.run = [](const RunContext&) {};
  return spec;
}

struct Fixture {
  std::shared_ptr<GatedPool> cpu = std::make_shared<GatedPool>();
  std::shared_ptr<GatedPool> chip = std::make_shared<GatedPool>();
  std::shared_ptr<const Gates> gates =
      std::make_shared<const Gates>(Gates{{"cpu", cpu}, {"loihi2", chip}});
  std::unique_ptr<AccessQueue> queue;
  Outcomes outcomes;

  explicit Fixture(QueueOptions options = {}, int cpu_workers = 1, bool with_chip = true) {
    std::vector<PoolConfig> pools;
    pools.push_back(Pool("cpu", cpu_workers));
    if (with_chip) pools.push_back(Pool("loihi2", 1));
    queue = *AccessQueue::Create(options, std::move(pools));
  }
  ~Fixture() {
    cpu->ReleaseAll();
    chip->ReleaseAll();
  }
  // Queues job `id`, reporting to `outcomes` unless `done` is given.
  absl::StatusOr<JobId> Queue(JobSpec spec, const std::string& id, JobCallback done = nullptr) {
    return queue->Submit(Work(std::move(spec), id, gates),
                         done ? std::move(done) : outcomes.For(id));
  }
  void Submit(const std::string& id, JobSpec spec) {
    ASSERT_TRUE(Queue(std::move(spec), id).ok()) << id;
  }
};

TEST(AccessQueueTest, RejectsBadPools) {
  EXPECT_EQ(AccessQueue::Create({}, {}).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<PoolConfig> twice = {Pool("cpu", 1), Pool("cpu", 1)};
  EXPECT_EQ(AccessQueue::Create({}, twice).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<PoolConfig> no_workers = {Pool("cpu", 0)};
  EXPECT_EQ(AccessQueue::Create({}, no_workers).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(AccessQueueTest, ServesMoreUrgentLevelsFirst) {
  Fixture f({}, 1, false);
  f.Submit("blocker", Spec("cpu", "a"));
  f.cpu->AwaitStarted(1);
  f.Submit("low", Spec("cpu", "a", 3));
  f.Submit("mid", Spec("cpu", "a", 2));
  f.Submit("high", Spec("cpu", "a", 1));
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(4);
  EXPECT_EQ(f.cpu->started(), (std::vector<std::string>{"blocker", "high", "mid", "low"}));
}

TEST(AccessQueueTest, QuietClientIsNotStarvedByAFloodingOne) {
  Fixture f(Limits(256, 128), 1, false);
  f.Submit("blocker", Spec("cpu", "flood"));
  f.cpu->AwaitStarted(1);
  for (int i = 0; i < 40; ++i) f.Submit("flood-" + std::to_string(i), Spec("cpu", "flood"));
  for (int i = 0; i < 4; ++i) f.Submit("quiet-" + std::to_string(i), Spec("cpu", "quiet"));
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(45);
  const std::vector<std::string> order = f.cpu->started();
  // Alternating service: the quiet client's 4 jobs all start within the first 9 after the
  // blocker, instead of after the flood's 40.
  int last_quiet = 0;
  for (int i = 0; i < static_cast<int>(order.size()); ++i) {
    if (order[i].rfind("quiet", 0) == 0) last_quiet = i;
  }
  EXPECT_LE(last_quiet, 9);
  // Within a client, first in first out.
  std::vector<std::string> flood;
  for (const std::string& id : order) {
    if (id.rfind("flood-", 0) == 0) flood.push_back(id);
  }
  ASSERT_EQ(flood.size(), 40u);
  for (int i = 0; i < 40; ++i) EXPECT_EQ(flood[i], "flood-" + std::to_string(i));
}

TEST(AccessQueueTest, WeightsSetTheShares) {
  Fixture f(Limits(256, 128), 1, false);
  f.Submit("blocker", Spec("cpu", "x"));
  f.cpu->AwaitStarted(1);
  for (int i = 0; i < 30; ++i) {
    JobSpec heavy = Spec("cpu", "heavy");
    heavy.weight = 3;
    f.Submit("heavy-" + std::to_string(i), heavy);
    f.Submit("light-" + std::to_string(i), Spec("cpu", "light"));
  }
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(61);
  const std::vector<std::string> order = f.cpu->started();
  int heavy = 0;
  for (int i = 1; i <= 20; ++i) heavy += order[i].rfind("heavy", 0) == 0;
  EXPECT_EQ(heavy, 15);  // 3:1 over the first 20 dispatches
}

TEST(AccessQueueTest, BoundedQueueRejectsWithResourceExhausted) {
  Fixture f(Limits(4, 3), 1, false);
  f.Submit("blocker", Spec("cpu", "a"));
  f.cpu->AwaitStarted(1);
  for (int i = 0; i < 3; ++i) f.Submit("a" + std::to_string(i), Spec("cpu", "a"));
  absl::StatusOr<JobId> over_client = f.Queue(Spec("cpu", "a"), "a3", [](JobEnd) {});
  EXPECT_EQ(over_client.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(over_client.status().message().find("max_queued_per_client"), std::string::npos);
  f.Submit("b0", Spec("cpu", "b"));
  absl::StatusOr<JobId> over_all = f.Queue(Spec("cpu", "b"), "b1", [](JobEnd) {});
  EXPECT_EQ(over_all.status().code(), absl::StatusCode::kResourceExhausted);
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(5);
  for (const char* id : {"blocker", "a0", "a1", "a2", "b0"}) {
    EXPECT_EQ(f.outcomes.Code(id), absl::StatusCode::kOk) << id;
  }
}

TEST(AccessQueueTest, ExpiredJobsAreNeverStarted) {
  Fixture f({}, 1, false);
  f.Submit("blocker", Spec("cpu", "a"));
  f.cpu->AwaitStarted(1);
  JobSpec hurried = Spec("cpu", "a");
  hurried.deadline = absl::Now() + absl::Milliseconds(50);
  f.Submit("hurried", hurried);
  f.outcomes.AwaitCount(1);  // expires while the blocker holds the worker
  EXPECT_EQ(f.outcomes.Code("hurried"), absl::StatusCode::kDeadlineExceeded);
  EXPECT_GE(f.outcomes.Get("hurried").queue_ms, 45);
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(2);
  EXPECT_EQ(f.cpu->started(), std::vector<std::string>{"blocker"});
  JobSpec late = Spec("cpu", "a");
  late.deadline = absl::Now() - absl::Milliseconds(1);
  EXPECT_EQ(f.Queue(late, "late", [](JobEnd) {}).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(AccessQueueTest, CancelWithdrawsQueuedWorkOnly) {
  Fixture f({}, 1, false);
  f.Submit("running", Spec("cpu", "a"));
  f.cpu->AwaitStarted(1);
  absl::StatusOr<JobId> queued = f.Queue(Spec("cpu", "a"), "queued");
  ASSERT_TRUE(queued.ok());
  EXPECT_TRUE(f.queue->Cancel(*queued));
  EXPECT_FALSE(f.queue->Cancel(*queued));  // already gone
  EXPECT_EQ(f.outcomes.Code("queued"), absl::StatusCode::kCancelled);
  EXPECT_FALSE(f.queue->Cancel(1));  // the running job cannot be withdrawn
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(2);
  EXPECT_EQ(f.outcomes.Code("running"), absl::StatusCode::kOk);
  EXPECT_EQ(f.cpu->started(), std::vector<std::string>{"running"});
  EXPECT_EQ(f.queue->queued(), 0);
}

TEST(AccessQueueTest, FallsBackToCpuWhenTheBackendIsAbsent) {
  Fixture f({}, 1, /*with_chip=*/false);
  EXPECT_EQ(f.Queue(Spec("loihi2", "a"), "x", [](JobEnd) {}).status().code(),
            absl::StatusCode::kUnavailable);
  JobSpec spec = Spec("loihi2", "a");
  spec.fallback_to_cpu = true;
  f.Submit("fallback", spec);
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(1);
  const JobEnd outcome = f.outcomes.Get("fallback");
  EXPECT_TRUE(outcome.status.ok());
  EXPECT_EQ(outcome.pool, "cpu");
  EXPECT_TRUE(outcome.fallback);
  EXPECT_NE(outcome.fallback_reason.find("not served"), std::string::npos);
}

TEST(AccessQueueTest, FallsBackToCpuWhenTheChipIsBusy) {
  Fixture f({}, 1, true);
  f.Submit("on-chip", Spec("loihi2", "a"));
  f.chip->AwaitStarted(1);
  JobSpec patient = Spec("loihi2", "a");
  f.Submit("waits-for-chip", patient);
  JobSpec flexible = Spec("loihi2", "a");
  flexible.fallback_to_cpu = true;
  f.Submit("flexible", flexible);
  f.cpu->AwaitStarted(1);  // the idle cpu worker took the flexible job
  EXPECT_EQ(f.cpu->started(), std::vector<std::string>{"flexible"});
  f.cpu->ReleaseAll();
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(3);
  EXPECT_TRUE(f.outcomes.Get("flexible").fallback);
  EXPECT_EQ(f.outcomes.Get("flexible").requested_backend, "loihi2");
  EXPECT_EQ(f.outcomes.Get("waits-for-chip").pool, "loihi2");
  EXPECT_FALSE(f.outcomes.Get("waits-for-chip").fallback);
}

TEST(AccessQueueTest, ChipSaturatingWakesCpuForFallbackJobs) {
  Fixture f({}, 1, true);
  // Both queued before any worker looks: the cpu worker must learn that the chip filled up.
  JobSpec flexible = Spec("loihi2", "a");
  flexible.fallback_to_cpu = true;
  f.Submit("k", flexible);
  f.Submit("j", flexible);
  f.chip->AwaitStarted(1);
  f.cpu->AwaitStarted(1);
  f.cpu->ReleaseAll();
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(2);
  EXPECT_NE(f.outcomes.Get("k").pool, f.outcomes.Get("j").pool);
}

TEST(AccessQueueTest, AnyGoesToWhicheverPoolIsFree) {
  Fixture f({}, 1, true);
  f.Submit("first", Spec(kAnyBackend, "a"));
  f.Submit("second", Spec(kAnyBackend, "a"));
  f.cpu->AwaitStarted(1);
  f.chip->AwaitStarted(1);
  f.cpu->ReleaseAll();
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(2);
  EXPECT_NE(f.outcomes.Get("first").pool, f.outcomes.Get("second").pool);
}

// While a caller hears of its job, the worker is still busy but the job no longer runs: what
// a stream's window counts (a snapshot of busy + queued once counted such a job twice).
TEST(AccessQueueTest, AnsweredJobsAreNoLongerRunningWhileTheirWorkerIsBusy) {
  Fixture f({}, 1, false);
  std::promise<PoolState> seen;
  ASSERT_TRUE(f.Queue(Spec("cpu", "a"), "job", [&](JobEnd) {
                 seen.set_value(f.queue->Pools().front());
               }).ok());
  f.cpu->AwaitStarted(1);
  EXPECT_EQ(f.queue->Pools().front().running, 1);
  f.cpu->ReleaseAll();
  const PoolState during = seen.get_future().get();
  EXPECT_EQ(during.busy, 1);
  EXPECT_EQ(during.running, 0);
}

TEST(AccessQueueTest, DrainFinishesWorkAndFailsWhatCannotStart) {
  Fixture f({}, 1, false);
  f.Submit("running", Spec("cpu", "a"));
  f.cpu->AwaitStarted(1);
  f.Submit("queued", Spec("cpu", "a"));
  std::thread releaser([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    f.cpu->Release(1);  // only the running job may finish before the deadline
  });
  const int failed = f.queue->Drain(absl::Now() + absl::Milliseconds(50));
  releaser.join();
  EXPECT_EQ(failed, 1);
  EXPECT_EQ(f.outcomes.Code("running"), absl::StatusCode::kOk);
  EXPECT_EQ(f.outcomes.Code("queued"), absl::StatusCode::kUnavailable);
  EXPECT_EQ(f.Queue(Spec("cpu", "a"), "after", [](JobEnd) {}).status().code(),
            absl::StatusCode::kUnavailable);
}

TEST(AccessQueueTest, PacksQueuedJobsThatFitOneWorkerTogether) {
  auto chip = std::make_shared<GatedPool>();
  auto gates = std::make_shared<const Gates>(Gates{{"loihi2", chip}});
  PoolConfig pool = Pool("loihi2", 1);
  // "big" jobs hold the chip alone; others fit three to a chip.
  pool.jobs_per_worker = [](const JobSpec& job) { return job.size >= 100 ? 1 : 3; };
  std::vector<PoolConfig> pools;
  pools.push_back(std::move(pool));
  auto queue = *AccessQueue::Create({}, std::move(pools));
  Outcomes outcomes;
  auto submit = [&](const std::string& id) {
    JobSpec spec = Spec("loihi2", "a");
    spec.size = id.rfind("big", 0) == 0 ? 100 : 10;
    ASSERT_TRUE(queue->Submit(Work(std::move(spec), id, gates), outcomes.For(id)).ok());
  };
  submit("first");
  chip->AwaitStarted(1);
  for (const char* id : {"s1", "big1", "s2", "s3", "s4"}) submit(id);
  chip->ReleaseAll();
  outcomes.AwaitCount(6);
  EXPECT_EQ(outcomes.Get("first").jobs_on_worker, 1);  // alone in the queue when it started
  // The next dispatch packs s1 with the next two small ones (big1 does not fit beside them),
  // then big1 alone, then s4.
  EXPECT_EQ(outcomes.Get("s1").jobs_on_worker, 3);
  EXPECT_EQ(outcomes.Get("s2").jobs_on_worker, 3);
  EXPECT_EQ(outcomes.Get("s3").jobs_on_worker, 3);
  EXPECT_EQ(outcomes.Get("big1").jobs_on_worker, 1);
  EXPECT_EQ(outcomes.Get("s4").jobs_on_worker, 1);
  EXPECT_EQ(chip->started(), (std::vector<std::string>{"first", "s1", "s2", "s3", "big1", "s4"}));
}

// Jobs of size 0 (a solve whose problem a front stage makes) are never packed.
TEST(AccessQueueTest, JobsWithoutASizeAreNeverPacked) {
  auto chip = std::make_shared<GatedPool>();
  auto gates = std::make_shared<const Gates>(Gates{{"loihi2", chip}});
  PoolConfig pool = Pool("loihi2", 1);
  pool.jobs_per_worker = [](const JobSpec&) { return 3; };
  std::vector<PoolConfig> pools;
  pools.push_back(std::move(pool));
  auto queue = *AccessQueue::Create({}, std::move(pools));
  Outcomes outcomes;
  for (const char* id : {"first", "e1", "e2", "e3"}) {
    ASSERT_TRUE(queue->Submit(Work(Spec("loihi2", "a"), id, gates), outcomes.For(id)).ok());
    if (std::string(id) == "first") chip->AwaitStarted(1);
  }
  chip->ReleaseAll();
  outcomes.AwaitCount(4);
  for (const char* id : {"first", "e1", "e2", "e3"}) {
    EXPECT_EQ(outcomes.Get(id).jobs_on_worker, 1) << id;
  }
}

// A run function that throws fails its job with INTERNAL naming the pool; the worker goes on.
TEST(AccessQueueTest, AJobThatThrowsFailsItselfOnly) {
  Fixture f({}, 1, false);
  JobSpec thrower = Spec("cpu", "a");
  thrower.run = [](const RunContext&) { throw std::runtime_error("boom"); };
  ASSERT_TRUE(f.queue->Submit(thrower, f.outcomes.For("thrower")).ok());
  f.Submit("after", Spec("cpu", "a"));
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(2);
  EXPECT_EQ(f.outcomes.Code("thrower"), absl::StatusCode::kInternal);
  EXPECT_NE(f.outcomes.Get("thrower").status.message().find("boom"), std::string::npos);
  EXPECT_EQ(f.outcomes.Code("after"), absl::StatusCode::kOk);
}

TEST(AccessQueueTest, RejectsBadSpecs) {
  Fixture f({}, 1, false);
  EXPECT_EQ(f.Queue(Spec("cpu", "a", 0), "p", [](JobEnd) {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(f.Queue(Spec("cpu", "a", 4), "p", [](JobEnd) {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  JobSpec weightless = Spec("cpu", "a");
  weightless.weight = 0;
  EXPECT_EQ(f.Queue(weightless, "p", [](JobEnd) {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// `spec` with a size, as the daemon's solves have (their correspondences): inline runs are
// predicted from the run time per unit of size.
JobSpec Sized(JobSpec spec, int size = 10) {
  spec.size = size;
  return spec;
}

// Runs one instant job of `backend` through the queue, so that its pool has a run time that
// RunInlineIfIdle can read.
void ProveFast(Fixture& f, const std::string& backend, const std::string& id) {
  f.Submit(id, Sized(Spec(backend, "warm-up")));
  const absl::Time give_up = absl::Now() + absl::Seconds(10);
  while (f.outcomes.Code(id) == absl::StatusCode::kUnknown && absl::Now() < give_up) {
    absl::SleepFor(absl::Milliseconds(1));
  }
  ASSERT_EQ(f.outcomes.Code(id), absl::StatusCode::kOk);
}

// A pool whose jobs have not yet run has no run time: nothing runs inline until it has one.
TEST(AccessQueueTest, InlineRunsOnlyOnPoolsWhoseRecentJobsWereFast) {
  Fixture f({}, 1, false);
  std::thread::id ran_on;
  JobSpec spec = Sized(Spec("cpu", "a"));
  spec.run = [&](const RunContext&) { ran_on = std::this_thread::get_id(); };
  EXPECT_FALSE(f.queue->RunInlineIfIdle(spec).has_value());
  ASSERT_TRUE(spec.run) << "a job not run inline is left to Submit";
  f.cpu->ReleaseAll();
  ProveFast(f, "cpu", "warm-up");
  const std::optional<JobEnd> end = f.queue->RunInlineIfIdle(spec);
  ASSERT_TRUE(end.has_value());
  EXPECT_TRUE(end->status.ok());
  EXPECT_TRUE(end->inline_run);
  EXPECT_EQ(end->pool, "cpu");
  EXPECT_EQ(ran_on, std::this_thread::get_id());
  EXPECT_EQ(f.queue->Pools().front().completed, 2);
  // The worker that ran the warm-up may still be returning from its callback; then it is idle.
  const absl::Time give_up = absl::Now() + absl::Seconds(10);
  while (f.queue->Pools().front().busy != 0 && absl::Now() < give_up) {
    absl::SleepFor(absl::Milliseconds(1));
  }
  EXPECT_EQ(f.queue->Pools().front().busy, 0);
}

TEST(AccessQueueTest, SlowPoolsAndAZeroLimitNeverRunInline) {
  QueueOptions off;
  off.inline_max_ms = 0;
  Fixture f(off, 1, false);
  f.cpu->ReleaseAll();
  ProveFast(f, "cpu", "warm-up");
  JobSpec spec = Sized(Spec("cpu", "a"));
  EXPECT_FALSE(f.queue->RunInlineIfIdle(spec).has_value());

  Fixture slow({}, 1, false);
  JobSpec sleeper = Sized(Spec("cpu", "a"));
  sleeper.run = [](const RunContext&) { absl::SleepFor(absl::Milliseconds(20)); };
  ASSERT_TRUE(slow.queue->Submit(sleeper, slow.outcomes.For("slow")).ok());
  slow.outcomes.AwaitCount(1);
  EXPECT_FALSE(slow.queue->RunInlineIfIdle(spec).has_value()) << "its jobs take 20 ms";
}

// Nothing jumps the queue: with any job of any client waiting, even for another pool, the
// job is queued as usual.
TEST(AccessQueueTest, InlineRunsNeverJumpTheQueue) {
  Fixture f({}, 1, true);
  f.cpu->ReleaseAll();
  ProveFast(f, "cpu", "warm-up");
  f.Submit("chip running", Spec("loihi2", "b"));
  f.chip->AwaitStarted(1);
  f.Submit("chip waiting", Spec("loihi2", "b"));
  JobSpec spec = Sized(Spec("cpu", "a"));
  EXPECT_FALSE(f.queue->RunInlineIfIdle(spec).has_value());
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(3);
  EXPECT_TRUE(f.queue->RunInlineIfIdle(spec).has_value()) << "once nothing waits";
  // Fallback jobs go through the queue, which reports the fallback.
  Fixture lone({}, 1, false);
  lone.cpu->ReleaseAll();
  ProveFast(lone, "cpu", "warm-up");
  JobSpec elsewhere = Sized(Spec("loihi2", "a"));
  elsewhere.fallback_to_cpu = true;
  EXPECT_FALSE(lone.queue->RunInlineIfIdle(elsewhere).has_value());
}

// An inline run holds a worker's place: a job submitted meanwhile to a 1-worker pool waits for
// it, and starts once it returns; Drain waits for it as for a worker's job.
TEST(AccessQueueTest, AnInlineRunTakesAWorkersPlace) {
  Fixture f({}, 1, false);
  f.cpu->Release(1);
  ProveFast(f, "cpu", "warm-up");
  std::optional<JobEnd> inline_end;
  std::thread caller([&] {
    JobSpec spec = Work(Sized(Spec("cpu", "a")), "inline", f.gates);
    inline_end = f.queue->RunInlineIfIdle(spec);
  });
  f.cpu->AwaitStarted(2);
  EXPECT_EQ(f.queue->Pools().front().busy, 1);
  f.Submit("queued", Spec("cpu", "b"));
  absl::SleepFor(absl::Milliseconds(100));
  EXPECT_EQ(f.cpu->started().size(), 2u) << "the queued job started beside the inline run";
  std::atomic<bool> drained{false};
  std::thread drainer([&] {
    f.queue->Drain(absl::InfiniteFuture());
    drained = true;
  });
  absl::SleepFor(absl::Milliseconds(50));
  EXPECT_FALSE(drained.load());
  f.cpu->Release(1);  // the inline run returns
  caller.join();
  ASSERT_TRUE(inline_end.has_value());
  EXPECT_TRUE(inline_end->status.ok());
  f.cpu->AwaitStarted(3);
  EXPECT_EQ(f.cpu->started().back(), "queued");
  f.cpu->ReleaseAll();
  drainer.join();
  EXPECT_EQ(f.outcomes.Code("queued"), absl::StatusCode::kOk);
}

// A worker that has run its job and is answering its caller computes nothing: a caller who
// has heard back and sends again at once runs inline even on a 1-worker pool.
TEST(AccessQueueTest, AnInlineRunMayTakeThePlaceOfAWorkerCallingBack) {
  Fixture f({}, 1, false);
  f.cpu->ReleaseAll();
  ProveFast(f, "cpu", "warm-up");
  std::promise<bool> ran_inline;
  ASSERT_TRUE(f.queue
                  ->Submit(Work(Sized(Spec("cpu", "a")), "queued", f.gates),
                           [&](JobEnd) {
                             JobSpec next = Sized(Spec("cpu", "a"));
                             ran_inline.set_value(f.queue->RunInlineIfIdle(next).has_value());
                           })
                  .ok());
  EXPECT_TRUE(ran_inline.get_future().get());
}

// The prediction scales with the job's size: a job 100 times the size of the pool's recent
// ones is not run inline though they were quick, and a job without a size (a solve behind a
// front stage, whose cost its size does not say) never is.
TEST(AccessQueueTest, InlineRunsArePredictedFromTheJobsSize) {
  QueueOptions options;
  options.inline_max_ms = 50;
  Fixture f(options, 1, false);
  JobSpec measured = Sized(Spec("cpu", "a"), 10);
  measured.run = [](const RunContext&) { absl::SleepFor(absl::Milliseconds(1)); };
  ASSERT_TRUE(f.queue->Submit(measured, f.outcomes.For("measured")).ok());
  f.outcomes.AwaitCount(1);
  JobSpec large = Sized(Spec("cpu", "a"), 1000);  // >= 100 ms predicted
  EXPECT_FALSE(f.queue->RunInlineIfIdle(large).has_value());
  JobSpec unsized = Spec("cpu", "a");
  EXPECT_FALSE(f.queue->RunInlineIfIdle(unsized).has_value());
  JobSpec alike = Sized(Spec("cpu", "a"), 10);
  EXPECT_TRUE(f.queue->RunInlineIfIdle(alike).has_value());
}

}  // namespace
}  // namespace neuropose::scheduler
