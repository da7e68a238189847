#include "server/daemon.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/notification.h"
#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/hardware_profile.h"
#include "backends/registry.h"
#include "base/mutex.h"
#include "base/status_macros.h"
#include "io/text_file.h"
#include "server/memory_release.h"

namespace neuropose::server {
namespace {

constexpr char kServiceName[] = "neuropose.v1.PoseService";
constexpr int kMetricsThreads = 8;
constexpr int kMetricsRequestTimeoutMs = 2000;

// The backend config of a NeuroPnP pool running `network` (its own, or the one a request names):
// v2 at its defaults; the paper's network at the pool's settings when they are the paper
// network's (paper, halting, fast), else with halting (the daemon's cpu default before v2).
backends::BackendConfig NetworkVariant(const BackendPoolConfig& pool, const std::string& network) {
  backends::BackendConfig config;
  if (network == "v2") {
    config.neuropnp = neuropnp::V2Options();
    config.loihi2 = backends::loihi2::Loihi2V2Options();
  } else if (pool.settings == "fast") {
    config.neuropnp = neuropnp::FastOptions();
  } else if (pool.settings != "paper") {
    config.neuropnp.halt_on_convergence = true;
  }
  config.polish_pose = pool.polish;
  return config;
}

// The network a NeuroPnP pool runs for a request that names none: v2 unless its settings are
// the paper network's (a loihi2 pool's empty settings are v2's).
std::string OwnNetwork(const BackendPoolConfig& pool) {
  return pool.settings == "v2" || (pool.name == "loihi2" && pool.settings.empty()) ? "v2" : "paper";
}

std::string KindOf(const std::string& name) {
  if (name == "cpu") return "neuropnp-cpu";
  if (name == "loihi2") return "neuropnp-loihi2-emulated";
  return "classical";
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> Credentials(const DaemonConfig& config) {
  if (config.tls_cert_file.empty()) return grpc::InsecureServerCredentials();
  ASSIGN_OR_RETURN(std::string cert, io::ReadTextFile(config.tls_cert_file));
  ASSIGN_OR_RETURN(std::string key, io::ReadTextFile(config.tls_key_file));
  grpc::SslServerCredentialsOptions options(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  if (!config.tls_client_ca_file.empty()) {
    ASSIGN_OR_RETURN(std::string ca, io::ReadTextFile(config.tls_client_ca_file));
    options.pem_root_certs = ca;
    options.client_certificate_request =
        config.require_client_cert ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                                   : GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  options.pem_key_cert_pairs.push_back({key, cert});
  return grpc::SslServerCredentials(options);
}

// The host part of HOST:PORT, brackets kept for IPv6.
// gRPC unlinks whatever file a Unix-socket address names before it binds, so a second daemon
// on the path of a running one would take it over silently. A socket that still accepts a
// connection is a running server's: UNAVAILABLE, as for a TCP port another daemon holds. One
// that refuses is a dead one's, which gRPC may replace.
absl::Status CheckUnixSocketFree(const std::string& listen) {
  std::string path = listen.substr(std::strlen("unix:"));
  if (absl::StartsWith(path, "//")) path = path.substr(2);  // unix:///abs/path
  sockaddr_un address{};
  if (path.empty() || path.size() >= sizeof(address.sun_path)) {
    return absl::InvalidArgumentError(absl::StrCat("listen: the socket path of '", listen,
                                                   "' must have 1..", sizeof(address.sun_path) - 1,
                                                   " bytes"));
  }
  address.sun_family = AF_UNIX;
  std::memcpy(address.sun_path, path.data(), path.size());
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return absl::OkStatus();  // gRPC's bind reports what is wrong
  const bool live =
      ::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) == 0;
  ::close(fd);
  if (live) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", listen, ": a running server holds that socket"));
  }
  return absl::OkStatus();
}

std::string HostOf(const std::string& address) {
  const size_t colon = address.rfind(':');
  return colon == std::string::npos ? address : address.substr(0, colon);
}

// How many jobs of a size fit one loihi2 worker's chip, for a packing pool. Sized for the larger
// of the networks a request may name: v2's holds every neuron and synapse of the paper's plus
// the depths (reprojection) and z -> chi (neuropnp/topology.h). A solve job's size is its
// correspondences (server/solve_jobs.h). The queue asks for every queued job at every dispatch,
// under its lock, and the answer needs a chip mapping (O(N)): each size is mapped once. Sizes
// are bounded by max_points, so is the cache.
std::function<int(const scheduler::JobSpec&)> Loihi2JobsPerWorker(neuropnp::SynapseLayout layout,
                                                                  int max_points) {
  struct Capacities {
    base::Mutex mu;
    std::vector<int> by_size ABSL_GUARDED_BY(mu);  // -1: not mapped yet
  };
  auto capacities = std::make_shared<Capacities>();
  {
    base::MutexLock lock(&capacities->mu);
    capacities->by_size.assign(static_cast<size_t>(std::clamp(max_points, 0, 1 << 20)) + 1, -1);
  }
  return [layout, capacities](const scheduler::JobSpec& job) {
    if (job.size < 1) return 0;
    const auto size = static_cast<size_t>(job.size);
    base::MutexLock lock(&capacities->mu);
    if (size < capacities->by_size.size() && capacities->by_size[size] >= 0) {
      return capacities->by_size[size];
    }
    const int fit = backends::loihi2::ProblemsPerChip(
        neuropnp::Topology(job.size, layout, neuropnp::Verification::kReprojection,
                           neuropnp::NetworkVersion::kV2),
        backends::loihi2::DefaultLoihi2Profile());
    if (size < capacities->by_size.size()) capacities->by_size[size] = fit;
    return fit;
  };
}

// The queue's pools and the backends behind them: each pool's own, and for a NeuroPnP pool the
// variant of the other network too.
struct Pools {
  std::vector<scheduler::PoolConfig> configs;
  SolveJobs::Backends backends;
};
absl::StatusOr<Pools> MakePools(const DaemonConfig& config,
                                const Daemon::BackendFactory& make_backend) {
  Pools out;
  for (const BackendPoolConfig& pool : config.backends) {
    const bool network_pool = backends::IsNetworkBackend(pool.name);
    const backends::BackendConfig backend_config =
        network_pool ? NetworkVariant(pool, OwnNetwork(pool))
                     : backends::BackendConfig{.polish_pose = pool.polish};
    ASSIGN_OR_RETURN(std::shared_ptr<const backends::PoseBackend> backend,
                     make_backend(pool.name, backend_config));
    out.backends[pool.name] = backend;
    if (network_pool) {
      // The pool's own network is the backend above; only the other one is made.
      for (const std::string network : {"paper", "v2"}) {
        auto& variant = out.backends[SolveJobs::BackendKey(pool.name, network)];
        if (network == OwnNetwork(pool)) {
          variant = backend;
        } else {
          ASSIGN_OR_RETURN(variant, make_backend(pool.name, NetworkVariant(pool, network)));
        }
      }
    }
    out.configs.push_back(scheduler::PoolConfig{
        .name = pool.name,
        .kind = KindOf(pool.name),
        .settings = pool.name == "loihi2" && pool.settings == "paper" ? "the paper's Loihi settings"
                                                                      : pool.settings,
        .workers = pool.workers,
        .serves_any = pool.serves_any,
        .jobs_per_worker =
            pool.name == "loihi2" && pool.pack
                ? Loihi2JobsPerWorker(backend_config.loihi2_layout, config.max_points)
                : nullptr});
  }
  return out;
}

}  // namespace

absl::StatusOr<std::unique_ptr<Daemon>> Daemon::Start(const DaemonConfig& config) {
  return Start(config, backends::MakeBackend);
}

absl::StatusOr<std::unique_ptr<Daemon>> Daemon::Start(const DaemonConfig& config,
                                                      const BackendFactory& make_backend) {
  RETURN_IF_ERROR(ValidateDaemonConfig(config));
  MapLargeBlocks();  // before the models and pools allocate
  std::unique_ptr<Daemon> daemon(new Daemon(config));
  ASSIGN_OR_RETURN(Pools pools, MakePools(config, make_backend));
  const backends::loihi2::HardwareProfile& profile = backends::loihi2::DefaultLoihi2Profile();
  scheduler::QueueOptions queue_options{.max_queued = config.max_queued,
                                        .max_queued_per_client = config.max_queued_per_client,
                                        .priority_levels = config.priority_levels,
                                        .inline_max_ms = config.inline_max_ms};
  auto solve_jobs = std::make_unique<SolveJobs>(std::move(pools.backends),
                                                backends::loihi2::HostCpuPowerOf(profile));
  ASSIGN_OR_RETURN(std::unique_ptr<scheduler::AccessQueue> queue,
                   scheduler::AccessQueue::Create(queue_options, std::move(pools.configs)));
  daemon->queue_ = std::move(queue);
  daemon->metrics_ = std::make_unique<ServiceMetrics>(daemon->queue_.get());
  ASSIGN_OR_RETURN(ServedModels models,
                   LoadServedModels(config.models_dir.empty() ? pipeline::DefaultModelsDirectory()
                                                              : config.models_dir,
                                    &daemon->unavailable_models_));
  daemon->solve_jobs_ = std::move(solve_jobs);
  daemon->service_ =
      std::make_unique<PoseServiceImpl>(config, daemon->queue_.get(), daemon->solve_jobs_.get(),
                                        daemon->metrics_.get(), std::move(models));
  RETURN_IF_ERROR(daemon->ServeMetrics());
  RETURN_IF_ERROR(daemon->ServeGrpc());
  if (config.memory_release_interval_ms > 0) {
    daemon->memory_release_ = std::make_unique<base::PeriodicThread>(
        "np-mem-release", absl::Milliseconds(config.memory_release_interval_ms),
        [] { ReleaseFreeMemory(); });
  }
  daemon->SetServing(true);
  return daemon;
}

absl::Status Daemon::ServeMetrics() {
  const DaemonConfig& config = config_;
  if (config.metrics_listen.empty()) return absl::OkStatus();
  try {
    // civetweb serves one connection per thread: a client that sends half a request holds
    // its thread until request_timeout_ms. More threads and a short timeout keep a few such
    // clients from blocking the scrape (a scrape itself takes milliseconds).
    exposer_ = std::make_unique<prometheus::Exposer>(std::vector<std::string>{
        "listening_ports", config.metrics_listen, "num_threads", std::to_string(kMetricsThreads),
        "request_timeout_ms", std::to_string(kMetricsRequestTimeoutMs)});
  } catch (const std::exception& e) {
    return absl::UnavailableError(
        absl::StrCat("cannot serve metrics on ", config.metrics_listen, ": ", e.what()));
  }
  exposer_->RegisterCollectable(metrics_->registry());
  exposer_->RegisterCollectable(metrics_->pool_collector());
  const std::vector<int> ports = exposer_->GetListeningPorts();
  if (ports.empty()) return absl::UnavailableError("metrics endpoint bound no port");
  metrics_address_ = absl::StrCat(HostOf(config.metrics_listen), ":", ports.front());
  return absl::OkStatus();
}

void ApplyServerSettings(const DaemonConfig& config, grpc::ServerBuilder& builder) {
  builder.SetMaxReceiveMessageSize(config.max_message_bytes);
  builder.SetMaxSendMessageSize(config.max_message_bytes);
  // Robots on flaky links: detect dead peers within ~40 s, and accept clients' keepalive pings
  // down to every 10 s even without calls in flight.
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 30000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
  // A port another daemon holds is an error, not a silent share (gRPC's default on Linux).
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
}

absl::Status Daemon::ServeGrpc() {
  const DaemonConfig& config = config_;
  ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials, Credentials(config));
  const bool unix_socket = absl::StartsWith(config.listen, "unix:");
  if (unix_socket) RETURN_IF_ERROR(CheckUnixSocketFree(config.listen));
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(config.listen, credentials, &port);
  builder.RegisterService(service_.get());
  ApplyServerSettings(config, builder);
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || port == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", config.listen));
  }
  address_ = unix_socket ? config.listen : absl::StrCat(HostOf(config.listen), ":", port);
  if (!config.health_listen.empty()) {
    // A server with no service of its own: the default health service is all it has.
    grpc::ServerBuilder health_builder;
    int health_port = 0;
    health_builder.AddListeningPort(config.health_listen, grpc::InsecureServerCredentials(),
                                    &health_port);
    health_builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
    health_server_ = health_builder.BuildAndStart();
    if (health_server_ == nullptr || health_port == 0) {
      return absl::UnavailableError(absl::StrCat("cannot listen on ", config.health_listen));
    }
    health_address_ = absl::StrCat(HostOf(config.health_listen), ":", health_port);
  }
  return absl::OkStatus();
}

Daemon::~Daemon() { Shutdown(); }

void Daemon::SetServing(bool serving) {
  for (grpc::Server* server : {server_.get(), health_server_.get()}) {
    if (server == nullptr) continue;
    grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
    health->SetServingStatus("", serving);
    health->SetServingStatus(kServiceName, serving);
  }
}

int Daemon::Shutdown() {
  {
    base::MutexLock lock(&shutdown_mu_);
    if (shutting_down_) {
      while (!shut_down_) shutdown_cv_.Wait(&shutdown_mu_);
      return failed_at_shutdown_;
    }
    shutting_down_ = true;
  }
  int failed = 0;
  if (server_) {
    metrics_->SetDraining();
    SetServing(false);
    // Streams stop reading and end once their frames are answered; new streams are refused.
    service_->BeginDrain();
    const absl::Time deadline = absl::Now() + absl::Milliseconds(config_.drain_deadline_ms);
    // The listener closes now, so that a balancer's next connection goes to another replica.
    // Unary calls gRPC took before it stopped accepting are still admitted and run: refusing
    // them would fail calls no balancer can move any more. Shutdown returns once every call
    // has finished; calls still open 2 s after the deadline are cancelled by gRPC.
    absl::Notification server_stopped;
    std::thread stop_server([&] {
      server_->Shutdown(absl::ToChronoTime(deadline + absl::Seconds(2)));
      server_stopped.Notify();
    });
    server_stopped.WaitForNotificationWithDeadline(deadline);
    // Whatever is still queued at the deadline fails with UNAVAILABLE, not silence.
    failed = queue_->Drain(absl::Now());
    stop_server.join();
    server_->Wait();
  }
  // Last, so that probes see NOT_SERVING for the whole drain.
  if (health_server_) {
    health_server_->Shutdown(absl::ToChronoTime(absl::Now() + absl::Seconds(1)));
    health_server_->Wait();
  }
  // civetweb's listener notices the stop on its next poll: up to ~2 s.
  exposer_.reset();
  {
    base::MutexLock lock(&shutdown_mu_);
    failed_at_shutdown_ = failed;
    shut_down_ = true;
  }
  shutdown_cv_.SignalAll();
  return failed;
}

void Daemon::Wait() {
  base::MutexLock lock(&shutdown_mu_);
  while (!shut_down_) shutdown_cv_.Wait(&shutdown_mu_);
}

int Daemon::memory_release_runs() const { return memory_release_ ? memory_release_->runs() : 0; }

std::shared_ptr<grpc::Channel> Daemon::InProcessChannel() const {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(config_.max_message_bytes);
  return server_->InProcessChannel(args);
}

std::string Daemon::model_names() const {
  std::string names;
  for (const auto& [name, served] : service_->models()) {
    absl::StrAppend(&names, names.empty() ? "" : ", ", name);
  }
  return names;
}

}  // namespace neuropose::server
