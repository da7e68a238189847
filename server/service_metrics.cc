#include "server/service_metrics.h"

#include <vector>

#include <prometheus/collectable.h>
#include <prometheus/metric_family.h>

#include "server/stack_memory.h"

namespace neuropose::server {
namespace {

using prometheus::ClientMetric;
using prometheus::MetricFamily;
using prometheus::MetricType;

const char* CodeName(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk:
      return "OK";
    case absl::StatusCode::kCancelled:
      return "CANCELLED";
    case absl::StatusCode::kUnknown:
      return "UNKNOWN";
    case absl::StatusCode::kInvalidArgument:
      return "INVALID_ARGUMENT";
    case absl::StatusCode::kDeadlineExceeded:
      return "DEADLINE_EXCEEDED";
    case absl::StatusCode::kNotFound:
      return "NOT_FOUND";
    case absl::StatusCode::kAlreadyExists:
      return "ALREADY_EXISTS";
    case absl::StatusCode::kPermissionDenied:
      return "PERMISSION_DENIED";
    case absl::StatusCode::kResourceExhausted:
      return "RESOURCE_EXHAUSTED";
    case absl::StatusCode::kFailedPrecondition:
      return "FAILED_PRECONDITION";
    case absl::StatusCode::kAborted:
      return "ABORTED";
    case absl::StatusCode::kOutOfRange:
      return "OUT_OF_RANGE";
    case absl::StatusCode::kUnimplemented:
      return "UNIMPLEMENTED";
    case absl::StatusCode::kInternal:
      return "INTERNAL";
    case absl::StatusCode::kUnavailable:
      return "UNAVAILABLE";
    case absl::StatusCode::kDataLoss:
      return "DATA_LOSS";
    case absl::StatusCode::kUnauthenticated:
      return "UNAUTHENTICATED";
    default:
      return "UNKNOWN";
  }
}

// The pools' state, read from the queue at scrape time rather than mirrored into gauges.
class PoolCollector : public prometheus::Collectable {
 public:
  PoolCollector(const scheduler::AccessQueue* queue, std::shared_ptr<std::atomic<bool>> draining)
      : queue_(queue), draining_(std::move(draining)) {}

  std::vector<MetricFamily> Collect() const override {
    MetricFamily depth{"neuropose_queue_depth",
                       "Jobs waiting for a worker, by the backend they named",
                       MetricType::Gauge,
                       {}};
    MetricFamily capacity{"neuropose_backend_capacity",
                          "Workers (cpu, classical) or emulated chips (loihi2) of a backend",
                          MetricType::Gauge,
                          {}};
    MetricFamily busy{
        "neuropose_backend_busy", "Workers of a backend running a job now", MetricType::Gauge, {}};
    MetricFamily busy_seconds{
        "neuropose_backend_busy_seconds_total",
        "Worker-seconds spent running jobs; rate() / capacity is the utilization",
        MetricType::Counter,
        {}};
    MetricFamily up{"neuropose_backend_up",
                    "1 while a backend takes new work, 0 while draining",
                    MetricType::Gauge,
                    {}};
    const bool daemon_draining = draining_->load();
    int pool_queued = 0;
    for (const scheduler::PoolState& pool : queue_->Pools()) {
      const std::vector<ClientMetric::Label> labels = {{"backend", pool.name}};
      auto gauge = [&](MetricFamily& family, double value) {
        ClientMetric metric;
        metric.label = labels;
        metric.gauge.value = value;
        family.metric.push_back(metric);
      };
      gauge(depth, pool.queued);
      gauge(capacity, pool.capacity);
      gauge(busy, pool.busy);
      gauge(up, pool.draining || daemon_draining ? 0 : 1);
      ClientMetric counter;
      counter.label = labels;
      counter.counter.value = pool.busy_seconds;
      busy_seconds.metric.push_back(counter);
      pool_queued += pool.queued;
    }
    MetricFamily limit{"neuropose_queue_limit",
                       "Jobs the queue holds at most (queue.max_queued); more are refused",
                       MetricType::Gauge,
                       {}};
    MetricFamily draining{"neuropose_draining",
                          "1 from SIGTERM (or Shutdown) until the daemon stops, else 0",
                          MetricType::Gauge,
                          {}};
    limit.metric.emplace_back().gauge.value = queue_->options().max_queued;
    draining.metric.emplace_back().gauge.value = daemon_draining ? 1 : 0;
    ClientMetric any;
    any.label = {{"backend", scheduler::kAnyBackend}};
    any.gauge.value = queue_->queued() - pool_queued;
    depth.metric.push_back(any);
    return {depth, capacity, busy, busy_seconds, up, limit, draining};
  }

 private:
  const scheduler::AccessQueue* queue_;
  std::shared_ptr<std::atomic<bool>> draining_;
};

}  // namespace

ServiceMetrics::ServiceMetrics(const scheduler::AccessQueue* queue)
    : registry_(std::make_shared<prometheus::Registry>()) {
  requests_ = &prometheus::BuildCounter()
                   .Name("neuropose_requests_total")
                   .Help("Requests (unary calls and stream frames) by rpc, backend and status")
                   .Register(*registry_);
  queue_wait_ = &prometheus::BuildHistogram()
                     .Name("neuropose_queue_wait_seconds")
                     .Help("Time from admission to a worker taking the job")
                     .Register(*registry_);
  compute_ = &prometheus::BuildHistogram()
                  .Name("neuropose_compute_seconds")
                  .Help("Backend solve time of a job")
                  .Register(*registry_);
  energy_ = &prometheus::BuildCounter()
                 .Name("neuropose_energy_joules_total")
                 .Help("Energy of the jobs run, by backend and source (measured or modeled)")
                 .Register(*registry_);
  inlier_ratio_ = &prometheus::BuildHistogram()
                       .Name("neuropose_inlier_ratio")
                       .Help("Inliers / correspondences of each pose found")
                       .Register(*registry_);
  fallbacks_ = &prometheus::BuildCounter()
                    .Name("neuropose_fallbacks_total")
                    .Help("Jobs run on cpu instead of the backend they named, by that backend")
                    .Register(*registry_);
  inline_jobs_ = &prometheus::BuildCounter()
                      .Name("neuropose_inline_jobs_total")
                      .Help(
                          "Jobs run on the RPC's own thread, without a hand-off to a worker "
                          "(queue.inline_max_ms), by backend")
                      .Register(*registry_);
  active_streams_ = &prometheus::BuildGauge()
                         .Name("neuropose_active_streams")
                         .Help("StreamPoses calls open now")
                         .Register(*registry_)
                         .Add({});
  budget_refusals_ = &prometheus::BuildCounter()
                          .Name("neuropose_budget_refusals_total")
                          .Help("streams and event stacks refused by a budget (the config key)")
                          .Register(*registry_);
  for (const char* budget : {"max_streams", "max_streams_per_client", "idle_timeout_ms",
                             StackMemoryLedger::kStreamBudget, StackMemoryLedger::kClientBudget,
                             StackMemoryLedger::kTotalBudget, StackMemoryLedger::kFrameClientBudget,
                             StackMemoryLedger::kFrameTotalBudget}) {
    budget_refusals_->Add({{"budget", budget}});  // every series exists from the start
  }
  stack_memory_ = &prometheus::BuildGauge()
                       .Name("neuropose_stack_memory_bytes")
                       .Help("bytes of event stacks held for queued jobs (sparse copies)")
                       .Register(*registry_)
                       .Add({});
  frame_memory_ = &prometheus::BuildGauge()
                       .Name("neuropose_frame_memory_bytes")
                       .Help(
                           "bytes reserved for open event streams' frame buffers, each at its "
                           "worst case (every page touched); resident memory is what events touch")
                       .Register(*registry_)
                       .Add({});
  pools_ = std::make_shared<PoolCollector>(queue, draining_);
}

void ServiceMetrics::BudgetRefused(const std::string& budget) {
  budget_refusals_->Add({{"budget", budget}}).Increment();
}

void ServiceMetrics::RecordRequest(const std::string& rpc, const std::string& backend,
                                   const absl::Status& status) {
  requests_->Add({{"rpc", rpc}, {"backend", backend}, {"code", CodeName(status.code())}})
      .Increment();
}

void ServiceMetrics::RecordJob(const JobOutcome& outcome, int correspondences) {
  if (outcome.pool.empty()) return;
  static const prometheus::Histogram::BucketBoundaries kSeconds = {
      0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 30};
  static const prometheus::Histogram::BucketBoundaries kRatio = {0.1, 0.2, 0.3, 0.4, 0.5,
                                                                 0.6, 0.7, 0.8, 0.9, 1.0};
  const prometheus::Labels labels = {{"backend", outcome.pool}};
  queue_wait_->Add(labels, kSeconds).Observe(outcome.queue_ms / 1e3);
  compute_->Add(labels, kSeconds).Observe(outcome.compute_ms / 1e3);
  if (outcome.inline_run) inline_jobs_->Add(labels).Increment();
  if (outcome.fallback) {
    // The requested backend is a registry name (the service checks it), so the set is bounded.
    fallbacks_->Add({{"requested_backend", outcome.requested_backend}}).Increment();
  }
  if (!outcome.result.ok()) return;
  if (!outcome.energy.source.empty()) {
    energy_->Add({{"backend", outcome.pool}, {"source", outcome.energy.source}})
        .Increment(outcome.energy.joules);
  }
  if (correspondences > 0) {
    inlier_ratio_->Add(labels, kRatio)
        .Observe(static_cast<double>(outcome.result->inliers.size()) / correspondences);
  }
}

}  // namespace neuropose::server
