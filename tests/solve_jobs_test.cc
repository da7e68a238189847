// The daemon's solves as access-queue jobs (server/solve_jobs.h, backends/solve_job.h): the
// pool's backend runs the problem, a front stage runs first on the same worker, and each job
// carries the energy it cost.
#include "server/solve_jobs.h"

#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace neuropose::server {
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
    if (problem.id == "throws") throw std::runtime_error("out of cheese");
    backends::SolveResult result;
    result.backend = name_;
    result.inliers = {0, 1, 2};
    return result;
  }

  void ReleaseAll() {
    std::lock_guard lock(mu_);
    permits_ += 1 << 20;
    gate_cv_.notify_all();
  }
  void AwaitStarted(size_t n) {
    std::unique_lock lock(mu_);
    ASSERT_TRUE(
        started_cv_.wait_for(lock, std::chrono::seconds(10), [&] { return started_.size() >= n; }));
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

class Outcomes {
 public:
  SolveCallback For(const std::string& id) {
    return [this, id](JobOutcome outcome) {
      std::lock_guard lock(mu_);
      EXPECT_FALSE(outcomes_.contains(id)) << id << " reported twice";
      outcomes_.emplace(id, std::move(outcome));
      cv_.notify_all();
    };
  }
  void AwaitCount(size_t n) {
    std::unique_lock lock(mu_);
    ASSERT_TRUE(
        cv_.wait_for(lock, std::chrono::seconds(10), [&] { return outcomes_.size() >= n; }));
  }
  JobOutcome Get(const std::string& id) {
    std::lock_guard lock(mu_);
    return outcomes_.at(id);
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, JobOutcome> outcomes_;
};

geometry::PnPProblem Problem(const std::string& id) {
  geometry::PnPProblem problem;
  problem.id = id;
  problem.points2d.resize(10);
  return problem;
}

scheduler::JobSpec Spec(const std::string& backend) {
  scheduler::JobSpec spec;
  spec.backend = backend;
  spec.client = "a";
  return spec;
}

struct Fixture {
  std::shared_ptr<GatedBackend> chip = std::make_shared<GatedBackend>("loihi2");
  SolveJobs jobs{{{"loihi2", chip}},
                 backends::HostCpuPower{.watts_per_core = 4, .source = "test power"}};
  std::unique_ptr<scheduler::AccessQueue> queue;
  Outcomes outcomes;

  // One loihi2 worker that packs three jobs of any size.
  Fixture() {
    scheduler::PoolConfig pool{.name = "loihi2", .kind = "test", .workers = 1};
    pool.jobs_per_worker = [](const scheduler::JobSpec&) { return 3; };
    std::vector<scheduler::PoolConfig> pools;
    pools.push_back(std::move(pool));
    queue = *scheduler::AccessQueue::Create({}, std::move(pools));
  }
  ~Fixture() { chip->ReleaseAll(); }
};

// A front stage runs on the worker of the pool that took the job, names that pool, hands the
// solver its problem, and adds its modeled energy; its error ends the job; such jobs are never
// packed.
TEST(SolveJobsTest, FrontStageRunsOnTheWorkerBeforeTheSolve) {
  Fixture f;
  std::mutex mu;
  std::vector<std::string> stage_pools;
  auto front = [&](const std::string& id, bool fail) {
    backends::SolveJob job;
    job.front_stage = [&, id,
                       fail](const std::string& on) -> absl::StatusOr<backends::FrontStageResult> {
      {
        std::lock_guard lock(mu);
        stage_pools.push_back(on);
      }
      if (fail) return absl::FailedPreconditionError("too few landmarks");
      backends::FrontStageResult result;
      result.problem = Problem(id + "-solved");
      result.modeled_energy = cost::Energy{.joules = 0.5, .source = "modeled", .detail = "stage"};
      return result;
    };
    ASSERT_TRUE(f.jobs.Submit(*f.queue, Spec("loihi2"), std::move(job), f.outcomes.For(id)).ok());
  };
  ASSERT_TRUE(f.jobs
                  .Submit(*f.queue, Spec("loihi2"), backends::SolveJob{.problem = Problem("first")},
                          f.outcomes.For("first"))
                  .ok());
  f.chip->AwaitStarted(1);
  front("e1", false);
  front("e2", true);
  front("e3", false);
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(4);
  EXPECT_EQ(f.chip->started(), (std::vector<std::string>{"first", "e1-solved", "e3-solved"}));
  EXPECT_EQ(stage_pools, (std::vector<std::string>{"loihi2", "loihi2", "loihi2"}));
  EXPECT_EQ(f.outcomes.Get("e1").jobs_on_worker, 1);
  EXPECT_EQ(f.outcomes.Get("e3").jobs_on_worker, 1);
  EXPECT_EQ(f.outcomes.Get("e2").result.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_GE(f.outcomes.Get("e1").energy.joules, 0.5);
  EXPECT_NE(f.outcomes.Get("e1").energy.detail.find("front stage: stage"), std::string::npos);
}

// Correspondence problems are packed by their size; each carries its result, the queue's
// account of it, and CPU energy priced at the given power.
TEST(SolveJobsTest, SolvesCarryTheirResultTimingAndEnergy) {
  Fixture f;
  for (const char* id : {"first", "p1", "p2", "p3"}) {
    ASSERT_TRUE(f.jobs
                    .Submit(*f.queue, Spec("loihi2"), backends::SolveJob{.problem = Problem(id)},
                            f.outcomes.For(id))
                    .ok());
    if (std::string(id) == "first") f.chip->AwaitStarted(1);
  }
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(4);
  const JobOutcome p1 = f.outcomes.Get("p1");
  ASSERT_TRUE(p1.result.ok()) << p1.result.status();
  EXPECT_EQ(p1.result->inliers, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(p1.pool, "loihi2");
  EXPECT_EQ(p1.requested_backend, "loihi2");
  EXPECT_EQ(p1.jobs_on_worker, 3);
  EXPECT_GE(p1.queue_ms, 0);
  EXPECT_EQ(p1.energy.source, "modeled");
  EXPECT_NE(p1.energy.detail.find("4.0 W per core (test power)"), std::string::npos)
      << p1.energy.detail;
}

// A backend that throws fails its own job with INTERNAL naming the pool; the next one runs.
TEST(SolveJobsTest, ABackendThatThrowsFailsItsJobOnly) {
  Fixture f;
  for (const char* id : {"throws", "after"}) {
    ASSERT_TRUE(f.jobs
                    .Submit(*f.queue, Spec("loihi2"), backends::SolveJob{.problem = Problem(id)},
                            f.outcomes.For(id))
                    .ok());
  }
  f.chip->ReleaseAll();
  f.outcomes.AwaitCount(2);
  const JobOutcome thrown = f.outcomes.Get("throws");
  EXPECT_EQ(thrown.result.status().code(), absl::StatusCode::kInternal);
  EXPECT_NE(thrown.result.status().message().find("the loihi2 backend failed: out of cheese"),
            std::string::npos);
  EXPECT_TRUE(f.outcomes.Get("after").result.ok());
}

}  // namespace
}  // namespace neuropose::server
