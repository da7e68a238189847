// neuroposed as an object: the backend pools and their access queue, the gRPC server (pose
// service, grpc.health.v1, reflection) and the metrics endpoint. main() and the tests both
// run the daemon through this class.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <prometheus/exposer.h>

#include "absl/status/statusor.h"
#include "backends/registry.h"
#include "base/mutex.h"
#include "base/periodic_thread.h"
#include "scheduler/access_queue.h"
#include "server/daemon_config.h"
#include "server/pose_service.h"
#include "server/service_metrics.h"

namespace neuropose::server {

// The settings of the daemon's gRPC server beside its port and services (message sizes,
// keepalive, port reuse): service_bench builds its reference echo server with the same.
void ApplyServerSettings(const DaemonConfig& config, grpc::ServerBuilder& builder);

class Daemon {
 public:
  // Builds the backends and binds both ports. INVALID_ARGUMENT for a bad config (or TLS files
  // that do not parse), NOT_FOUND for unreadable TLS files, UNAVAILABLE when a port cannot
  // be bound.
  static absl::StatusOr<std::unique_ptr<Daemon>> Start(const DaemonConfig& config);
  // The same with the pools' backends made by `make_backend` instead of the registry: for
  // tests that need a backend the daemon never serves (one that hangs or throws).
  using BackendFactory = std::function<absl::StatusOr<std::unique_ptr<backends::PoseBackend>>(
      std::string_view name, const backends::BackendConfig& config)>;
  static absl::StatusOr<std::unique_ptr<Daemon>> Start(const DaemonConfig& config,
                                                       const BackendFactory& make_backend);
  // Shuts down (with the config's drain deadline) if Shutdown was not called.
  ~Daemon();

  // The address actually bound (port 0 resolved).
  const std::string& address() const { return address_; }
  // "" when metrics are off.
  const std::string& metrics_address() const { return metrics_address_; }
  // "" without health_listen.
  const std::string& health_address() const { return health_address_; }
  // The SPose models served, comma-separated ("" when none).
  std::string model_names() const;
  // The models found but not served, each with why (their reference data is missing).
  const std::vector<std::string>& unavailable_models() const { return unavailable_models_; }

  // Graceful shutdown: health NOT_SERVING, no new calls, accepted work finishes (queued jobs
  // still waiting after the drain deadline get UNAVAILABLE), open streams end with UNAVAILABLE
  // once answered, then the server stops. Returns the number of queued jobs that had to be
  // failed. Idempotent.
  int Shutdown();

  // Blocks until Shutdown has completed.
  void Wait();

  scheduler::AccessQueue& queue() { return *queue_; }
  // The event-stack bytes the streams hold, against their budgets.
  const StackMemoryLedger& stack_memory() const { return *service_->stack_memory(); }
  const StackMemoryLedger& frame_memory() const { return *service_->frame_memory(); }
  int open_streams() const { return service_->open_streams(); }
  // How often the allocator's free memory was given back so far (memory_release_interval_ms;
  // whether or not there was any); 0 when that is off.
  int memory_release_runs() const;
  // A channel to the pose service inside this process, without a socket: for drivers that
  // run the daemon in-process (the API fuzzer, fuzz/api_fuzzer.cc).
  std::shared_ptr<grpc::Channel> InProcessChannel() const;

 private:
  explicit Daemon(DaemonConfig config) : config_(std::move(config)) {}
  // The steps of Start after the service exists: the Prometheus endpoint (when configured),
  // then the gRPC server and the plaintext health server (when configured).
  absl::Status ServeMetrics();
  absl::Status ServeGrpc();
  // grpc.health.v1 for "" and the pose service, on every server this daemon runs.
  void SetServing(bool serving);

  DaemonConfig config_;
  std::unique_ptr<SolveJobs> solve_jobs_;
  std::unique_ptr<scheduler::AccessQueue> queue_;
  std::unique_ptr<ServiceMetrics> metrics_;
  std::unique_ptr<PoseServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<grpc::Server> health_server_;  // plaintext grpc.health.v1 only, or null
  std::unique_ptr<prometheus::Exposer> exposer_;
  // Gives the allocator's free memory back (server/memory_release.h); null when the config
  // turns it off.
  std::unique_ptr<base::PeriodicThread> memory_release_;
  std::string address_;
  std::string metrics_address_;
  std::vector<std::string> unavailable_models_;
  std::string health_address_;
  base::Mutex shutdown_mu_;
  base::CondVar shutdown_cv_;
  bool shut_down_ ABSL_GUARDED_BY(shutdown_mu_) = false;
  bool shutting_down_ ABSL_GUARDED_BY(shutdown_mu_) = false;
  int failed_at_shutdown_ ABSL_GUARDED_BY(shutdown_mu_) = 0;
};

}  // namespace neuropose::server
