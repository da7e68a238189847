// neuroposed's Prometheus metrics (names and meanings: docs/service.md, "Metrics"). Label sets are
// bounded: backend names come from the daemon's configuration (plus "none" for requests that
// never reached one), status codes from gRPC's fixed list; never a client identity.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include "absl/status/status.h"
#include "scheduler/access_queue.h"
#include "server/solve_jobs.h"

namespace neuropose::server {

inline constexpr char kNoBackend[] = "none";

class ServiceMetrics {
 public:
  // `queue` is read at every scrape for the pools' gauges; it must outlive the registry's use.
  explicit ServiceMetrics(const scheduler::AccessQueue* queue);

  // What an exposer serves: the registry of counters and histograms, and the pools' gauges.
  std::shared_ptr<prometheus::Registry> registry() const { return registry_; }
  std::shared_ptr<prometheus::Collectable> pool_collector() const { return pools_; }

  // One request (a unary call or a stream frame) ended with `status` on `backend`
  // (kNoBackend when it never ran).
  void RecordRequest(const std::string& rpc, const std::string& backend,
                     const absl::Status& status);
  // A job that ran: its waits, energy, inlier ratio and fallback.
  void RecordJob(const JobOutcome& outcome, int correspondences);

  void StreamOpened() { active_streams_->Increment(); }
  void StreamClosed() { active_streams_->Decrement(); }
  // A budget refused something: `budget` is one of the config keys max_streams,
  // max_streams_per_client, idle_timeout_ms, max_stack_mib_per_stream, max_stack_mib_per_client.
  void BudgetRefused(const std::string& budget);
  // Bytes of event stacks held for queued jobs, over every stream.
  void SetStackMemory(int64_t bytes) { stack_memory_->Set(static_cast<double>(bytes)); }
  void SetFrameMemory(int64_t bytes) { frame_memory_->Set(static_cast<double>(bytes)); }
  // From SIGTERM (Daemon::Shutdown) on: neuropose_draining 1, every backend_up 0.
  void SetDraining() { draining_->store(true); }

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Counter>* requests_;
  prometheus::Family<prometheus::Histogram>* queue_wait_;
  prometheus::Family<prometheus::Histogram>* compute_;
  prometheus::Family<prometheus::Counter>* energy_;
  prometheus::Family<prometheus::Histogram>* inlier_ratio_;
  prometheus::Family<prometheus::Counter>* fallbacks_;
  prometheus::Family<prometheus::Counter>* inline_jobs_;
  prometheus::Gauge* active_streams_;
  prometheus::Family<prometheus::Counter>* budget_refusals_;
  prometheus::Gauge* stack_memory_;
  prometheus::Gauge* frame_memory_;
  std::shared_ptr<std::atomic<bool>> draining_ = std::make_shared<std::atomic<bool>>(false);
  std::shared_ptr<prometheus::Collectable> pools_;
};

}  // namespace neuropose::server
