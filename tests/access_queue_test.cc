// The shared access queue on its own: order of service, bounds, deadlines, cancellation,
// fallback and drain, with a backend whose solves the test releases one by one.
#include "scheduler/access_queue.h"

#include <atomic>
#include <condition_variable>
#include <future>
#include <mutex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace neuropose::scheduler {
namespace {

// A backend that records which problems it ran, in order, and blocks each solve until the
// test opens the gate for it.
class GatedBackend : public backends::PoseBackend {
 public:
  explicit GatedBackend(std::string name) : name_(std::move(name)) {}
  std::string_view name() const override { return name_; }

  absl::StatusOr<backends::SolveResult> Solve(const geometry::PnPProblem& problem,
                                              uint64_t /*seed*/) const override {
    std::unique_lock lock(mu_);
    started_.push_back(problem.id);
    started_cv_.notify_all();
    gate_cv_.wait(lock, [&] { return permits_ > 0; });
    --permits_;
    backends::SolveResult result;
    result.backend = name_;
    result.inliers = {0, 1, 2};
    return result;
  }

  void Release(int n = 1) {
    std::lock_guard lock(mu_);
    permits_ += n;
    gate_cv_.notify_all();
  }
  void ReleaseAll() { Release(1 << 20); }
  // Waits until `n` solves have started.
  void AwaitStarted(size_t n) {
    std::unique_lock lock(mu_);
    ASSERT_TRUE(
        started_cv_.wait_for(lock, std::chrono::seconds(10), [&] { return started_.size() >= n; }))
        << "only " << started_.size() << " of " << n << " solves started";
  }
  std::vector<std::string> started() const {
    std::lock_guard lock(mu_);
    return started_;
  }

 private:
  std::string name_;
  mutable std::mutex mu_;
  mutable std::condition_variable gate_cv_;
  mutable std::condition_variable started_cv_;
  mutable int permits_ = 0;
  mutable std::vector<std::string> started_;
};

// Collects every callback; checks that each job reports exactly once.
class Outcomes {
 public:
  JobCallback For(const std::string& id) {
    return [this, id](JobOutcome outcome) {
      std::lock_guard lock(mu_);
      EXPECT_FALSE(outcomes_.contains(id)) << id << " reported twice";
      outcomes_.emplace(id, std::move(outcome));
      cv_.notify_all();
    };
  }
  void AwaitCount(size_t n) {
    std::unique_lock lock(mu_);
    ASSERT_TRUE(cv_.wait_for(lock, std::chrono::seconds(10), [&] { return outcomes_.size() >= n; }))
        << outcomes_.size() << " of " << n << " outcomes";
  }
  absl::StatusCode Code(const std::string& id) {
    std::lock_guard lock(mu_);
    auto it = outcomes_.find(id);
    return it == outcomes_.end() ? absl::StatusCode::kUnknown : it->second.result.status().code();
  }
  JobOutcome Get(const std::string& id) {
    std::lock_guard lock(mu_);
    return outcomes_.at(id);
  }
  size_t size() {
    std::lock_guard lock(mu_);
    return outcomes_.size();
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, JobOutcome> outcomes_;
};

geometry::PnPProblem Problem(const std::string& id) {
  geometry::PnPProblem problem;
  problem.id = id;
  return problem;
}

QueueOptions Limits(int max_queued, int max_queued_per_client) {
  QueueOptions options;
  options.max_queued = max_queued;
  options.max_queued_per_client = max_queued_per_client;
  return options;
}

PoolConfig Pool(const std::string& name, int workers, std::shared_ptr<GatedBackend> backend) {
  PoolConfig pool;
  pool.name = name;
  pool.kind = "test";
  pool.workers = workers;
  pool.backend = std::move(backend);
  return pool;
}

JobSpec Spec(const std::string& backend, const std::string& client, int priority = 1) {
  JobSpec spec;
  spec.backend = backend;
  spec.client = client;
  spec.priority = priority;
  return spec;
}

struct Fixture {
  std::shared_ptr<GatedBackend> cpu = std::make_shared<GatedBackend>("cpu");
  std::shared_ptr<GatedBackend> chip = std::make_shared<GatedBackend>("loihi2");
  std::unique_ptr<AccessQueue> queue;
  Outcomes outcomes;

  explicit Fixture(QueueOptions options = {}, int cpu_workers = 1, bool with_chip = true) {
    std::vector<PoolConfig> pools;
    pools.push_back(Pool("cpu", cpu_workers, cpu));
    if (with_chip) pools.push_back(Pool("loihi2", 1, chip));
    queue = *AccessQueue::Create(options, std::move(pools));
  }
  ~Fixture() {
    cpu->ReleaseAll();
    chip->ReleaseAll();
  }
  void Submit(const std::string& id, JobSpec spec) {
    ASSERT_TRUE(queue->Submit(std::move(spec), Problem(id), 0, outcomes.For(id)).ok()) << id;
  }
};

TEST(AccessQueueTest, RejectsBadPools) {
  EXPECT_EQ(AccessQueue::Create({}, {}).status().code(), absl::StatusCode::kInvalidArgument);
  auto backend = std::make_shared<GatedBackend>("cpu");
  std::vector<PoolConfig> twice = {Pool("cpu", 1, backend), Pool("cpu", 1, backend)};
  EXPECT_EQ(AccessQueue::Create({}, twice).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<PoolConfig> no_workers = {Pool("cpu", 0, backend)};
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
  absl::StatusOr<JobId> over_client = f.queue->Submit(Spec("cpu", "a"), Problem("a3"), 0, {});
  EXPECT_EQ(over_client.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(over_client.status().message().find("max_queued_per_client"), std::string::npos);
  f.Submit("b0", Spec("cpu", "b"));
  absl::StatusOr<JobId> over_all = f.queue->Submit(Spec("cpu", "b"), Problem("b1"), 0, {});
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
  EXPECT_EQ(f.queue->Submit(late, Problem("late"), 0, {}).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(AccessQueueTest, CancelWithdrawsQueuedWorkOnly) {
  Fixture f({}, 1, false);
  f.Submit("running", Spec("cpu", "a"));
  f.cpu->AwaitStarted(1);
  absl::StatusOr<JobId> queued =
      f.queue->Submit(Spec("cpu", "a"), Problem("queued"), 0, f.outcomes.For("queued"));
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
  EXPECT_EQ(f.queue->Submit(Spec("loihi2", "a"), Problem("x"), 0, {}).status().code(),
            absl::StatusCode::kUnavailable);
  JobSpec spec = Spec("loihi2", "a");
  spec.fallback_to_cpu = true;
  f.Submit("fallback", spec);
  f.cpu->ReleaseAll();
  f.outcomes.AwaitCount(1);
  const JobOutcome outcome = f.outcomes.Get("fallback");
  EXPECT_TRUE(outcome.result.ok());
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
  ASSERT_TRUE(f.queue
                  ->Submit(Spec("cpu", "a"), Problem("job"), 0,
                           [&](JobOutcome) { seen.set_value(f.queue->Pools().front()); })
                  .ok());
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
  EXPECT_EQ(f.queue->Submit(Spec("cpu", "a"), Problem("after"), 0, {}).status().code(),
            absl::StatusCode::kUnavailable);
}

TEST(AccessQueueTest, PacksQueuedJobsThatFitOneWorkerTogether) {
  auto chip = std::make_shared<GatedBackend>("loihi2");
  PoolConfig pool = Pool("loihi2", 1, chip);
  // "big" problems hold the chip alone; others fit three to a chip.
  pool.jobs_per_worker = [](const geometry::PnPProblem& problem) {
    return problem.id.rfind("big", 0) == 0 ? 1 : 3;
  };
  std::vector<PoolConfig> pools;
  pools.push_back(std::move(pool));
  auto queue = *AccessQueue::Create({}, std::move(pools));
  Outcomes outcomes;
  auto submit = [&](const std::string& id) {
    ASSERT_TRUE(queue->Submit(Spec("loihi2", "a"), Problem(id), 0, outcomes.For(id)).ok());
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

// A front stage runs on the worker of the pool that took the job, names that pool, hands the
// solver its problem, and adds its modeled energy; its error ends the job; such jobs are never
// packed.
TEST(AccessQueueTest, FrontStageRunsOnTheWorkerBeforeTheSolve) {
  auto chip = std::make_shared<GatedBackend>("loihi2");
  PoolConfig pool = Pool("loihi2", 1, chip);
  pool.jobs_per_worker = [](const geometry::PnPProblem&) { return 3; };
  std::vector<PoolConfig> pools;
  pools.push_back(std::move(pool));
  auto queue = *AccessQueue::Create({}, std::move(pools));
  Outcomes outcomes;
  std::mutex mu;
  std::vector<std::string> stage_pools;
  auto front = [&](const std::string& id, bool fail) {
    JobSpec spec = Spec("loihi2", "a");
    spec.front_stage = [&, id, fail](const std::string& on) -> absl::StatusOr<FrontStageResult> {
      {
        std::lock_guard lock(mu);
        stage_pools.push_back(on);
      }
      if (fail) return absl::FailedPreconditionError("too few landmarks");
      FrontStageResult result;
      result.problem = Problem(id + "-solved");
      result.modeled_energy = JobEnergy{.joules = 0.5, .source = "modeled", .detail = "stage"};
      return result;
    };
    ASSERT_TRUE(queue->Submit(std::move(spec), Problem(id), 0, outcomes.For(id)).ok());
  };
  ASSERT_TRUE(queue->Submit(Spec("loihi2", "a"), Problem("first"), 0, outcomes.For("first")).ok());
  chip->AwaitStarted(1);
  front("e1", false);
  front("e2", true);
  front("e3", false);
  chip->ReleaseAll();
  outcomes.AwaitCount(4);
  EXPECT_EQ(chip->started(), (std::vector<std::string>{"first", "e1-solved", "e3-solved"}));
  EXPECT_EQ(stage_pools, (std::vector<std::string>{"loihi2", "loihi2", "loihi2"}));
  EXPECT_EQ(outcomes.Get("e1").jobs_on_worker, 1);
  EXPECT_EQ(outcomes.Get("e3").jobs_on_worker, 1);
  EXPECT_EQ(outcomes.Code("e2"), absl::StatusCode::kFailedPrecondition);
  EXPECT_GE(outcomes.Get("e1").energy.joules, 0.5);
  EXPECT_NE(outcomes.Get("e1").energy.detail.find("front stage: stage"), std::string::npos);
}

TEST(AccessQueueTest, RejectsBadSpecs) {
  Fixture f({}, 1, false);
  EXPECT_EQ(f.queue->Submit(Spec("cpu", "a", 0), Problem("p"), 0, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(f.queue->Submit(Spec("cpu", "a", 4), Problem("p"), 0, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  JobSpec weightless = Spec("cpu", "a");
  weightless.weight = 0;
  EXPECT_EQ(f.queue->Submit(weightless, Problem("p"), 0, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace neuropose::scheduler
