// The service's own cost: unary latency and throughput with 1, 8 and 64 concurrent clients and
// streaming frames per second through neuroposed on loopback, against the same solves done in
// process. Daemon and clients share this machine's cores, as a robot's co-located client would.
// Run: tools/setup.sh bench (or build/bench/service_bench [--requests N] [--backend B]).
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "backends/registry.h"
#include "eval/instances.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "proto/correspondences.h"
#include "server/daemon.h"

namespace neuropose {
namespace {

struct Figures {
  std::string label;
  int clients = 0;
  int requests = 0;
  int errors = 0;
  int lost = 0;  // requests without a result or with a wrong id
  double seconds = 0;
  std::vector<double> latencies_ms;
  // The daemon's own account of each answered request (unary rows).
  double server_queue_ms = 0;
  double server_compute_ms = 0;
  // Per request: client latency minus the daemon's measured solve time of that request. Paired,
  // so that drift in solve time (a shared VM) cancels out.
  std::vector<double> overheads_ms;

  double Percentile(double q) const {
    if (latencies_ms.empty()) return 0;
    std::vector<double> sorted = latencies_ms;
    std::sort(sorted.begin(), sorted.end());
    const size_t index = std::min(sorted.size() - 1, static_cast<size_t>(q * sorted.size()));
    return sorted[index];
  }
  double PerSecond() const { return seconds > 0 ? requests / seconds : 0; }
};

v1::SolveRequest ToRequest(const geometry::PnPProblem& problem, const std::string& backend,
                           const std::string& id) {
  v1::SolveRequest request;
  request.set_id(id);
  request.mutable_options()->set_backend(backend);
  request.mutable_options()->set_seed(1);
  *request.mutable_correspondences() = CorrespondencesFromProblem(problem);
  return request;
}

double MsSince(absl::Time start) { return absl::ToDoubleMilliseconds(absl::Now() - start); }

// `threads` threads solving `requests` problems in process, round robin over the instances.
Figures InProcess(const backends::PoseBackend& backend,
                  const std::vector<eval::PnPInstance>& instances, int threads, int requests) {
  Figures figures{.label = absl::StrCat("in process, ", threads, " thread(s)"),
                  .clients = threads,
                  .requests = requests};
  std::vector<std::vector<double>> latencies(threads);
  std::atomic<int> errors{0};
  const absl::Time start = absl::Now();
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int k = t; k < requests; k += threads) {
        const absl::Time begin = absl::Now();
        auto result = backend.Solve(instances[k % instances.size()].problem, 1);
        latencies[t].push_back(MsSince(begin));
        if (!result.ok()) ++errors;
      }
    });
  }
  for (auto& t : pool) t.join();
  figures.seconds = MsSince(start) / 1e3;
  figures.errors = errors.load();
  for (auto& l : latencies)
    figures.latencies_ms.insert(figures.latencies_ms.end(), l.begin(), l.end());
  return figures;
}

Figures Unary(const std::string& address, const std::vector<v1::SolveRequest>& requests,
              int clients, int total) {
  Figures figures{.label = absl::StrCat("unary, ", clients, " client(s)"),
                  .clients = clients,
                  .requests = total};
  std::vector<std::vector<double>> latencies(clients);
  std::vector<double> queue_ms(clients, 0), compute_ms(clients, 0);
  std::vector<std::vector<double>> overheads(clients);
  std::atomic<int> errors{0};
  std::atomic<int> lost{0};
  const absl::Time start = absl::Now();
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      auto stub = v1::PoseService::NewStub(
          grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
      for (int k = c; k < total; k += clients) {
        v1::SolveRequest request = requests[k % requests.size()];
        request.set_id(std::to_string(k));
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
        context.AddMetadata("x-neuropose-client", absl::StrCat("robot-", c));
        v1::PoseResult result;
        const absl::Time begin = absl::Now();
        const grpc::Status status = stub->SolvePnP(&context, request, &result);
        latencies[c].push_back(MsSince(begin));
        if (!status.ok()) {
          ++errors;
          std::fprintf(stderr, "error: %s\n", status.error_message().c_str());
        } else if (result.id() != request.id()) {
          ++lost;
        } else {
          queue_ms[c] += result.timing().queue_ms();
          compute_ms[c] += result.timing().compute_ms();
          overheads[c].push_back(latencies[c].back() - result.timing().compute_ms());
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  figures.seconds = MsSince(start) / 1e3;
  figures.errors = errors.load();
  figures.lost = lost.load();
  for (auto& l : latencies)
    figures.latencies_ms.insert(figures.latencies_ms.end(), l.begin(), l.end());
  for (auto& o : overheads)
    figures.overheads_ms.insert(figures.overheads_ms.end(), o.begin(), o.end());
  const int answered = std::max(1, total - figures.errors - figures.lost);
  figures.server_queue_ms = std::accumulate(queue_ms.begin(), queue_ms.end(), 0.0) / answered;
  figures.server_compute_ms = std::accumulate(compute_ms.begin(), compute_ms.end(), 0.0) / answered;
  return figures;
}

double PercentileOf(std::vector<double> values, double q) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(q * values.size()))];
}

Figures Streams(const std::string& address, const std::vector<v1::SolveRequest>& requests,
                int streams, int total) {
  Figures figures{.label = absl::StrCat("stream, ", streams, " stream(s)"),
                  .clients = streams,
                  .requests = total};
  std::atomic<int> errors{0};
  std::atomic<int> lost{0};
  std::vector<std::vector<double>> latencies(streams);
  const absl::Time start = absl::Now();
  std::vector<std::thread> threads;
  for (int s = 0; s < streams; ++s) {
    threads.emplace_back([&, s] {
      auto stub = v1::PoseService::NewStub(
          grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
      grpc::ClientContext context;
      context.AddMetadata("x-neuropose-client", absl::StrCat("robot-", s));
      auto stream = stub->StreamPoses(&context);
      const int mine = (total - s + streams - 1) / streams;
      std::vector<absl::Time> sent(mine);
      std::thread writer([&] {
        for (int k = 0; k < mine; ++k) {
          v1::PoseFrame frame;
          frame.set_sequence(k + 1);
          *frame.mutable_request() = requests[k % requests.size()];
          sent[k] = absl::Now();
          if (!stream->Write(frame)) break;
        }
        stream->WritesDone();
      });
      v1::PoseResult result;
      uint64_t expected = 1;
      while (stream->Read(&result)) {
        if (result.sequence() != expected) ++lost;
        if (result.status().code() != 0) ++errors;
        if (expected <= sent.size()) latencies[s].push_back(MsSince(sent[expected - 1]));
        ++expected;
      }
      writer.join();
      if (!stream->Finish().ok()) ++errors;
      lost += mine - static_cast<int>(expected - 1);
    });
  }
  for (auto& t : threads) t.join();
  figures.seconds = MsSince(start) / 1e3;
  figures.errors = errors.load();
  figures.lost = lost.load();
  for (auto& l : latencies)
    figures.latencies_ms.insert(figures.latencies_ms.end(), l.begin(), l.end());
  return figures;
}

void Print(const Figures& f) {
  std::printf("| %-28s | %6d | %8.1f | %8.3f | %8.3f | %8.3f | %6d | %4d |\n", f.label.c_str(),
              f.requests, f.PerSecond(), f.Percentile(0.5), f.Percentile(0.99),
              f.latencies_ms.empty()
                  ? 0.0
                  : std::accumulate(f.latencies_ms.begin(), f.latencies_ms.end(), 0.0) /
                        f.latencies_ms.size(),
              f.errors, f.lost);
}

// The bare RPC on this machine, in ms (after 50 warm-up calls): ListBackends touches no queue
// and no solver.
std::vector<double> BareRpcMs(const std::string& address) {
  std::vector<double> rpc_ms;
  auto stub =
      v1::PoseService::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  for (int i = 0; i < 500; ++i) {
    grpc::ClientContext context;
    v1::ListBackendsResponse response;
    const absl::Time begin = absl::Now();
    stub->ListBackends(&context, {}, &response);
    if (i >= 50) rpc_ms.push_back(MsSince(begin));
  }
  return rpc_ms;
}

// Every row of the table, for the summary under it.
struct Rows {
  Figures in1, in2, u1, u8, u64, s1, s8;
};

void PrintSummary(const Rows& rows, const std::vector<double>& rpc_ms, int workers) {
  const auto& [in1, in2, u1, u8, u64, s1, s8] = rows;
  const double overhead_p50 = PercentileOf(u1.overheads_ms, 0.5);
  const double overhead_p99 = PercentileOf(u1.overheads_ms, 0.99);
  std::printf(
      "\nService overhead, 1 client, per request (latency - the daemon's solve time of it): "
      "p50 %.3f ms, p99 %.3f ms = %.1f%% (p50) of the in-process p50 solve of %.3f ms "
      "(target <= 10%%)\n",
      overhead_p50, overhead_p99, 100 * overhead_p50 / in1.Percentile(0.5), in1.Percentile(0.5));
  std::printf("  a bare RPC (ListBackends) on this machine: p50 %.3f ms, p99 %.3f ms\n",
              PercentileOf(rpc_ms, 0.5), PercentileOf(rpc_ms, 0.99));
  std::printf(
      "  the daemon's means: queue %.3f ms, solve %.3f ms; unpaired p50 difference "
      "(unary - in process): %.3f ms\n",
      u1.server_queue_ms, u1.server_compute_ms, u1.Percentile(0.5) - in1.Percentile(0.5));
  std::printf(
      "Streams send frames back to back, so their latency is mostly waiting behind their own "
      "earlier frames (window 8 per stream).\n");
  std::printf(
      "Throughput vs in process on %d threads: unary 8 clients %.1f%%, 64 clients %.1f%%, "
      "stream 1 %.1f%%, 8 streams %.1f%%\n",
      workers, 100 * u8.PerSecond() / in2.PerSecond(), 100 * u64.PerSecond() / in2.PerSecond(),
      100 * s1.PerSecond() / in2.PerSecond(), 100 * s8.PerSecond() / in2.PerSecond());
  std::printf("Errors or lost results at 64 clients: %d\n", u64.errors + u64.lost);
}

}  // namespace
}  // namespace neuropose

int main(int argc, char** argv) {
  using namespace neuropose;
  int requests = 400;
  std::string backend = "cpu";
  int n = 25;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--requests")) requests = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--backend")) backend = argv[i + 1];
    if (!std::strcmp(argv[i], "--n")) n = std::atoi(argv[i + 1]);
  }
  const int workers = 2;  // the reference machine's cores
  const std::vector<eval::PnPInstance> instances = eval::RandomCubeInstances(n, 16, 1025);
  std::vector<v1::SolveRequest> wire;
  for (const auto& instance : instances) wire.push_back(ToRequest(instance.problem, backend, ""));

  backends::BackendConfig config;
  if (backend == "cpu") config.neuropnp.halt_on_convergence = true;
  auto local = *backends::MakeBackend(backend, config);

  server::DaemonConfig daemon_config;
  daemon_config.listen = "127.0.0.1:0";
  daemon_config.metrics_listen = "";
  daemon_config.backends = {{.name = backend,
                             .workers = workers,
                             .settings = backend == "cpu" ? "halting" : "",
                             .serves_any = true}};
  daemon_config.max_queued = 4096;
  daemon_config.max_queued_per_client = 4096;
  auto daemon = *server::Daemon::Start(daemon_config);

  std::printf(
      "service_bench: backend %s (%s), N = %d, 30%% outliers, %d requests per row, "
      "%d workers, %u hardware threads\n\n",
      backend.c_str(), backend == "cpu" ? "halting" : "default", n, requests, workers,
      std::thread::hardware_concurrency());
  std::printf("| %-28s | %6s | %8s | %8s | %8s | %8s | %6s | %4s |\n", "run", "solves", "per s",
              "p50 ms", "p99 ms", "mean ms", "errors", "lost");
  std::printf(
      "|------------------------------|--------|----------|----------|----------|----------|-------"
      "-|------|\n");
  InProcess(*local, instances, 1, 40);  // warm-up
  const Figures in1 = InProcess(*local, instances, 1, requests);
  Print(in1);
  const Figures in2 = InProcess(*local, instances, workers, requests);
  Print(in2);
  Unary(daemon->address(), wire, 1, 40);  // warm-up: channels, threads
  const Figures u1 = Unary(daemon->address(), wire, 1, requests);
  Print(u1);
  const Figures u8 = Unary(daemon->address(), wire, 8, requests);
  Print(u8);
  const Figures u64 = Unary(daemon->address(), wire, 64, requests);
  Print(u64);
  const Figures s1 = Streams(daemon->address(), wire, 1, requests);
  Print(s1);
  const Figures s8 = Streams(daemon->address(), wire, 8, requests);
  Print(s8);

  const std::vector<double> rpc_ms = BareRpcMs(daemon->address());
  PrintSummary({in1, in2, u1, u8, u64, s1, s8}, rpc_ms, workers);
  daemon->Shutdown();
  return (u64.errors + u64.lost + u8.errors + u8.lost + s8.errors + s8.lost) == 0 ? 0 : 1;
}
