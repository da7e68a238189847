// The neuropose.v1.PoseService implementation on gRPC's callback API: it authenticates each
// call, checks each request, and hands solves to the shared access queue.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>

#include "base/mutex.h"
#include "base/periodic_thread.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "scheduler/access_queue.h"
#include "server/client_identity.h"
#include "server/daemon_config.h"
#include "server/event_stream.h"
#include "server/feed_threads.h"
#include "server/proto_convert.h"
#include "server/service_metrics.h"
#include "server/solve_jobs.h"

namespace neuropose::server {

class PoseStreamReactor;

// Every method takes its messages as raw bytes and parses them here, so that bytes that are not
// the method's message get INVALID_ARGUMENT saying so (in band on a stream, which goes on)
// rather than gRPC's UNIMPLEMENTED without a message, or a silent end of a stream's reads.
using PoseServiceBase = v1::PoseService::WithRawCallbackMethod_SolvePnP<
    v1::PoseService::WithRawCallbackMethod_StreamPoses<
        v1::PoseService::WithRawCallbackMethod_ListBackends<
            v1::PoseService::WithRawCallbackMethod_ListModels<v1::PoseService::Service>>>>;

class PoseServiceImpl final : public PoseServiceBase {
 public:
  // `queue`, `solve_jobs` and `metrics` must outlive the service.
  PoseServiceImpl(const DaemonConfig& config, scheduler::AccessQueue* queue,
                  const SolveJobs* solve_jobs, ServiceMetrics* metrics, ServedModels models = {});
  // Stops the idle-stream reaper.
  ~PoseServiceImpl() override;

  grpc::ServerUnaryReactor* SolvePnP(grpc::CallbackServerContext* context,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override;
  grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* StreamPoses(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* ListBackends(grpc::CallbackServerContext* context,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;

  // New calls get UNAVAILABLE from now on; open streams answer what they have read and end
  // with UNAVAILABLE.
  void BeginDrain();
  int open_streams() const { return open_streams_.load(); }

  // For the reactors.
  struct Admission {
    scheduler::JobSpec spec;
    geometry::PnPProblem problem;
    uint64_t seed = 0;
    std::string network;
  };
  absl::StatusOr<ClientIdentity> Authenticate(grpc::CallbackServerContext* context) const;
  absl::StatusOr<Admission> Admit(const ClientIdentity& identity, const v1::SolveRequest& request,
                                  absl::Time rpc_deadline) const;
  // The job spec of `options` (backend, priority, deadline, fair share), checked.
  absl::StatusOr<scheduler::JobSpec> JobSpecFor(const ClientIdentity& identity,
                                                const v1::SolveOptions& options,
                                                absl::Time rpc_deadline) const;
  const ServedModels& models() const { return models_; }
  double default_threshold_px() const { return config_.default_threshold_px; }
  scheduler::AccessQueue& queue() { return *queue_; }
  // Queues a solve (SolveJobs::Submit on this service's queue).
  absl::StatusOr<scheduler::JobId> SubmitSolve(scheduler::JobSpec spec, backends::SolveJob job,
                                               SolveCallback done) {
    return solve_jobs_->Submit(*queue_, std::move(spec), std::move(job), std::move(done));
  }
  // Solves on the caller's thread when the queue allows (SolveJobs::RunInlineIfIdle); nullopt
  // leaves `spec` and `job` for SubmitSolve.
  std::optional<JobOutcome> SolveInlineIfIdle(scheduler::JobSpec& spec, backends::SolveJob& job) {
    return solve_jobs_->RunInlineIfIdle(*queue_, spec, job);
  }
  const backends::HostCpuPower& host_cpu_power() const { return solve_jobs_->power(); }
  ServiceMetrics& metrics() { return *metrics_; }
  int stream_window() const { return config_.stream_max_in_flight; }
  bool draining() const { return draining_.load(); }
  const std::shared_ptr<StackMemoryLedger>& stack_memory() const { return stack_memory_; }
  const std::shared_ptr<StackMemoryLedger>& frame_memory() const { return frame_memory_; }
  FeedThreads& feed_threads() { return feed_threads_; }
  void StreamEnded(PoseStreamReactor* stream);

 private:
  const DaemonConfig config_;
  const InputLimits limits_;
  const ClientAuthenticator authenticator_;
  scheduler::AccessQueue* queue_;
  const SolveJobs* solve_jobs_;
  ServiceMetrics* metrics_;
  const ServedModels models_;
  // The admission checks of a new stream: total and per-client stream counts.
  absl::Status AdmitStream(const ClientIdentity& identity, PoseStreamReactor* stream);
  // Ends streams idle for longer than streams.idle_timeout_ms.
  void ReapIdleStreams();

  const std::shared_ptr<StackMemoryLedger> stack_memory_;  // stacks waiting for a backend
  const std::shared_ptr<StackMemoryLedger> frame_memory_;  // open event streams' frame buffers
  std::atomic<bool> draining_{false};
  std::atomic<int> open_streams_{0};
  base::Mutex streams_mu_;
  std::set<PoseStreamReactor*> streams_ ABSL_GUARDED_BY(streams_mu_);
  // Admitted streams and their client, and admitted streams per client.
  std::map<PoseStreamReactor*, std::string> admitted_ ABSL_GUARDED_BY(streams_mu_);
  std::map<std::string, int> client_streams_ ABSL_GUARDED_BY(streams_mu_);
  std::unique_ptr<base::PeriodicThread> reaper_;  // null without streams.idle_timeout_ms
  // Last, so destroyed first: a task it still runs may end a stream (StreamEnded) or return
  // bytes to the ledgers.
  FeedThreads feed_threads_;
};

}  // namespace neuropose::server
