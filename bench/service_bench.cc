// The service's own cost. First the lean request path (issue 16): opencv-epnp solved in process,
// a bare unary echo on a server with the daemon's settings, and SolvePnP through the daemon
// (inline runs on and off), round by round on the same problems; and streams paced at 30 frames
// per second. Then unary latency and throughput with 1, 8 and 64 concurrent clients and
// streaming frames per second through neuroposed on loopback, against the same solves done in
// process. Daemon and clients share this machine's cores, as a robot's co-located client would.
// Run: tools/setup.sh bench (or build/bench/service_bench [--requests N] [--backend B]).
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <unistd.h>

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

// The bare RPC beside the daemon's: the pose service's calls answering the id alone, on a
// server with the daemon's settings, so that the difference to the daemon is the daemon's work.
class BareEcho final : public v1::PoseService::CallbackService {
 public:
  grpc::ServerUnaryReactor* SolvePnP(grpc::CallbackServerContext* context,
                                     const v1::SolveRequest* request,
                                     v1::PoseResult* result) override {
    result->set_id(request->id());
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

  grpc::ServerBidiReactor<v1::PoseFrame, v1::PoseResult>* StreamPoses(
      grpc::CallbackServerContext*) override {
    // One frame at a time: read, answer, read again.
    class Echo final : public grpc::ServerBidiReactor<v1::PoseFrame, v1::PoseResult> {
     public:
      Echo() { StartRead(&frame_); }
      void OnReadDone(bool ok) override {
        if (!ok) return Finish(grpc::Status::OK);
        result_.set_sequence(frame_.sequence());
        result_.set_id(frame_.request().id());
        StartWrite(&result_);
      }
      void OnWriteDone(bool ok) override {
        if (!ok) return Finish(grpc::Status::CANCELLED);
        StartRead(&frame_);
      }
      void OnDone() override { delete this; }

     private:
      v1::PoseFrame frame_;
      v1::PoseResult result_;
    };
    return new Echo;
  }
};

// The echo server, with the daemon's server settings, on a loopback port and, when
// `unix_address` is given, on that Unix socket too.
std::unique_ptr<grpc::Server> StartBareEcho(BareEcho& service, std::string& address,
                                            const std::string& unix_address = "") {
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  if (!unix_address.empty()) {
    builder.AddListeningPort(unix_address, grpc::InsecureServerCredentials());
  }
  builder.RegisterService(&service);
  server::ApplyServerSettings(server::DaemonConfig{}, builder);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  address = absl::StrCat("127.0.0.1:", port);
  return server;
}

// One lean-path round: the same problem in process, echoed, and solved through each daemon.
struct LeanRound {
  size_t instance = 0;
  double in_process_ms = 0;
  std::vector<double> echo_ms;    // per echo address
  std::vector<double> daemon_ms;  // per daemon address
};

double TimedSolvePnP(v1::PoseService::Stub& stub, const v1::SolveRequest& request, int* errors) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  v1::PoseResult result;
  const absl::Time begin = absl::Now();
  const grpc::Status status = stub.SolvePnP(&context, request, &result);
  const double ms = MsSince(begin);
  if (!status.ok() || result.id() != request.id()) ++*errors;
  return ms;
}

std::unique_ptr<v1::PoseService::Stub> StubFor(const std::string& address) {
  return v1::PoseService::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

std::vector<LeanRound> LeanRounds(const backends::PoseBackend& backend,
                                  const std::vector<eval::PnPInstance>& instances,
                                  const std::vector<v1::SolveRequest>& requests,
                                  const std::vector<std::string>& echo_addresses,
                                  const std::vector<std::string>& daemon_addresses, int rounds,
                                  int* errors) {
  std::vector<std::unique_ptr<v1::PoseService::Stub>> echoes, daemons;
  for (const std::string& address : echo_addresses) echoes.push_back(StubFor(address));
  for (const std::string& address : daemon_addresses) daemons.push_back(StubFor(address));
  std::vector<v1::PoseService::Stub*> stubs;  // the echoes, then the daemons
  for (auto& stub : echoes) stubs.push_back(stub.get());
  for (auto& stub : daemons) stubs.push_back(stub.get());
  std::vector<LeanRound> out;
  std::mt19937 rng(17);
  const int warm_up = 50;
  for (int k = 0; k < warm_up + rounds; ++k) {
    LeanRound round{.instance = k % instances.size()};
    v1::SolveRequest request = requests[round.instance];
    request.set_id(std::to_string(k));
    const absl::Time begin = absl::Now();
    if (!backend.Solve(instances[round.instance].problem, 1).ok()) ++*errors;
    round.in_process_ms = MsSince(begin);
    // The calls in a new order each round: the first after the solve finds the machine's
    // threads asleep and pays for their wake-ups, which a fixed order would charge to one path.
    std::vector<double> ms(stubs.size(), 0.0);
    std::vector<size_t> order(stubs.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    for (size_t i : order) ms[i] = TimedSolvePnP(*stubs[i], request, errors);
    round.echo_ms.assign(ms.begin(), ms.begin() + static_cast<std::ptrdiff_t>(echoes.size()));
    round.daemon_ms.assign(ms.begin() + static_cast<std::ptrdiff_t>(echoes.size()), ms.end());
    if (k >= warm_up) out.push_back(std::move(round));
  }
  return out;
}

// Calls each(k) for k = 0, 1, ... < frames, call k at k/fps s from now (or at once, when the
// calls before it ran late), until one returns false.
template <typename Each>
void AtPace(double fps, int frames, Each each) {
  const absl::Duration period = absl::Seconds(1 / fps);
  absl::Time next = absl::Now();
  for (int k = 0; k < frames; ++k) {
    absl::SleepFor(next - absl::Now());
    next += period;
    if (!each(k)) return;
  }
}

// One stream sending a frame every 1/fps s, each once the last is answered; the latency of
// each frame, and of frame k's problem, requests[k % size].
std::vector<double> PacedStreamMs(const std::string& address,
                                  const std::vector<v1::SolveRequest>& requests, double fps,
                                  int frames, int* errors) {
  auto stub = StubFor(address);
  grpc::ClientContext context;
  auto stream = stub->StreamPoses(&context);
  std::vector<double> latencies;
  AtPace(fps, frames, [&](int k) {
    v1::PoseFrame frame;
    frame.set_sequence(k + 1);
    *frame.mutable_request() = requests[k % requests.size()];
    const absl::Time sent = absl::Now();
    v1::PoseResult result;
    if (!stream->Write(frame) || !stream->Read(&result)) {
      ++*errors;
      return false;
    }
    latencies.push_back(MsSince(sent));
    if (result.status().code() != 0 || result.sequence() != static_cast<uint64_t>(k + 1)) ++*errors;
    return true;
  });
  stream->WritesDone();
  if (!stream->Finish().ok()) ++*errors;
  return latencies;
}

// The same frames solved in process at the same pace: frame k every 1/fps s.
std::vector<double> PacedInProcessMs(const backends::PoseBackend& backend,
                                     const std::vector<eval::PnPInstance>& instances, double fps,
                                     int frames, int* errors) {
  std::vector<double> latencies;
  AtPace(fps, frames, [&](int k) {
    const absl::Time begin = absl::Now();
    if (!backend.Solve(instances[k % instances.size()].problem, 1).ok()) ++*errors;
    latencies.push_back(MsSince(begin));
    return true;
  });
  return latencies;
}

// Streams at 30 frames/s: the daemon's per-frame latency over the in-process solve of the same
// frame at the same pace (a robot's solves wake from the same idle gaps), beside the bare
// echo's stream latency at that rate.
void PrintPacedStreams(const std::string& label, const backends::PoseBackend& backend,
                       const std::vector<eval::PnPInstance>& instances,
                       const std::string& daemon_address, const std::string& echo_address,
                       const std::vector<v1::SolveRequest>& requests, int* errors) {
  constexpr double kFps = 30;
  constexpr int kFrames = 150;
  const std::vector<double> in_process =
      PacedInProcessMs(backend, instances, kFps, kFrames, errors);
  const std::vector<double> daemon = PacedStreamMs(daemon_address, requests, kFps, kFrames, errors);
  const std::vector<double> echo = PacedStreamMs(echo_address, requests, kFps, kFrames, errors);
  std::vector<double> over_in_process;
  for (size_t k = 0; k < daemon.size() && k < in_process.size(); ++k) {
    over_in_process.push_back(daemon[k] - in_process[k]);
  }
  const double solve_p50 = PercentileOf(in_process, 0.5);
  std::printf(
      "%s, one stream at %.0f frames/s, %d frames: per-frame overhead over the same frames solved "
      "in process at that pace, p50 %.3f ms (p99 %.3f) = %.1f%% of their p50 solve of %.3f ms "
      "(target <= 5%%); the bare echo's stream at the same rate: p50 %.3f ms\n",
      label.c_str(), kFps, kFrames, PercentileOf(over_in_process, 0.5),
      PercentileOf(over_in_process, 0.99), 100 * PercentileOf(over_in_process, 0.5) / solve_p50,
      solve_p50, PercentileOf(echo, 0.5));
}

// One stream at the maximum rate (frames back to back, window 8) against the same frames in
// process on 2 threads, in 5 alternating blocks so that this VM's drift falls on both alike:
// the per-frame overhead is the median over blocks of (in-process rate / stream rate) - 1.
// Returns the errors and lost frames.
int PrintMaxRateStream(const std::string& label, const backends::PoseBackend& backend,
                       const std::vector<eval::PnPInstance>& instances, const std::string& address,
                       const std::vector<v1::SolveRequest>& requests, int frames) {
  constexpr int kBlocks = 5;
  const int per_block = std::max(16, frames / kBlocks);
  Streams(address, requests, 1, 100);  // warm-up: the channel's flow-control windows
  std::vector<double> overheads, stream_rates, in_process_rates;
  int errors = 0;
  for (int b = 0; b < kBlocks; ++b) {
    const Figures in2 = InProcess(backend, instances, 2, per_block);
    const Figures s1 = Streams(address, requests, 1, per_block);
    errors += s1.errors + s1.lost + in2.errors;
    in_process_rates.push_back(in2.PerSecond());
    stream_rates.push_back(s1.PerSecond());
    overheads.push_back(in2.PerSecond() / s1.PerSecond() - 1);
  }
  std::printf(
      "%s, one stream at the maximum rate (back to back, window 8), %d blocks of %d frames "
      "alternating with the same frames in process on 2 threads: median %.1f frames/s against "
      "%.1f; per-frame overhead, median over blocks %.1f%% (range %.1f%% .. %.1f%%; target <= "
      "5%%)\n",
      label.c_str(), kBlocks, per_block, PercentileOf(stream_rates, 0.5),
      PercentileOf(in_process_rates, 0.5), 100 * PercentileOf(overheads, 0.5),
      100 * *std::min_element(overheads.begin(), overheads.end()),
      100 * *std::max_element(overheads.begin(), overheads.end()));
  return errors;
}

// The lean request path with opencv-epnp: 2 workers each in three daemons, on loopback with
// inline runs (the default) and without, and on a Unix socket with them, beside a bare echo
// server on both transports. Returns the errors it saw.
int LeanPath(int rounds, int stream_frames) {
  const std::string backend_name = "opencv-epnp";
  const std::vector<eval::PnPInstance> instances = eval::RandomCubeInstances(25, 16, 1025);
  std::vector<v1::SolveRequest> requests;
  for (const auto& instance : instances) {
    requests.push_back(ToRequest(instance.problem, backend_name, ""));
  }
  auto local = *backends::MakeBackend(backend_name, {});
  const std::string socket_dir = absl::StrCat("/tmp/service_bench_", ::getpid());
  std::filesystem::create_directories(socket_dir);
  auto start_daemon = [&](const std::string& listen, double inline_max_ms) {
    server::DaemonConfig config;
    config.listen = listen;
    config.metrics_listen = "";
    config.backends = {{.name = backend_name, .workers = 2, .serves_any = true}};
    config.inline_max_ms = inline_max_ms;
    return *server::Daemon::Start(config);
  };
  const double inline_on = server::DaemonConfig{}.inline_max_ms;
  auto inline_daemon = start_daemon("127.0.0.1:0", inline_on);
  auto queued_daemon = start_daemon("127.0.0.1:0", 0);
  auto unix_daemon = start_daemon(absl::StrCat("unix:", socket_dir, "/daemon.sock"), inline_on);
  BareEcho echo_service;
  std::string echo_address;
  const std::string unix_echo_address = absl::StrCat("unix:", socket_dir, "/echo.sock");
  std::unique_ptr<grpc::Server> echo_server =
      StartBareEcho(echo_service, echo_address, unix_echo_address);

  int errors = 0;
  const std::vector<LeanRound> lean =
      LeanRounds(*local, instances, requests, {echo_address, unix_echo_address},
                 {inline_daemon->address(), queued_daemon->address(), unix_daemon->address()},
                 rounds, &errors);
  // Each daemon against the echo on its own transport.
  constexpr int kDaemons = 3;
  const int echo_of[kDaemons] = {0, 0, 1};
  const char* const names[kDaemons] = {"Loopback, inline runs on", "Loopback, inline runs off",
                                       "Unix socket, inline runs on"};
  std::vector<double> in_process, echo[2], through[kDaemons], over_echo[kDaemons];
  for (const LeanRound& round : lean) {
    in_process.push_back(round.in_process_ms);
    for (int e = 0; e < 2; ++e) echo[e].push_back(round.echo_ms[e]);
    for (int d = 0; d < kDaemons; ++d) {
      through[d].push_back(round.daemon_ms[d]);
      over_echo[d].push_back(round.daemon_ms[d] - round.echo_ms[echo_of[d]] - round.in_process_ms);
    }
  }
  std::printf(
      "The lean request path: %s, N = 25, 30%% outliers, 1 client, %d rounds of (in process, then "
      "in a shuffled order a bare echo on loopback and on a Unix socket and SolvePnP through each "
      "daemon) on the same problem\n\n",
      backend_name.c_str(), rounds);
  std::printf("| %-52s | %8s | %8s |\n", "path", "p50 ms", "p99 ms");
  std::printf("|------------------------------------------------------|----------|----------|\n");
  auto row = [](const char* label, const std::vector<double>& ms) {
    std::printf("| %-52s | %8.3f | %8.3f |\n", label, PercentileOf(ms, 0.5),
                PercentileOf(ms, 0.99));
  };
  row("in process", in_process);
  row("bare unary echo, loopback (daemon's server settings)", echo[0]);
  row("bare unary echo, Unix socket", echo[1]);
  row("SolvePnP, loopback (inline runs on: default)", through[0]);
  row("SolvePnP, loopback (queue.inline_max_ms 0)", through[1]);
  row("SolvePnP, Unix socket (inline runs on)", through[2]);
  std::printf("\n");
  for (int d = 0; d < kDaemons; ++d) {
    std::printf(
        "%s: the daemon's overhead over the bare RPC, p50 of per-round (SolvePnP - echo - in "
        "process): %.3f ms (p99 %.3f; target <= 0.15, moonshot <= 0.05); end to end / in "
        "process, p50s: %.3f (target <= 1.2)\n",
        names[d], PercentileOf(over_echo[d], 0.5), PercentileOf(over_echo[d], 0.99),
        PercentileOf(through[d], 0.5) / PercentileOf(in_process, 0.5));
  }
  std::printf("\n");
  PrintPacedStreams(backend_name, *local, instances, inline_daemon->address(), echo_address,
                    requests, &errors);
  PrintPacedStreams(backend_name + " (Unix socket)", *local, instances, unix_daemon->address(),
                    unix_echo_address, requests, &errors);
  if (stream_frames > 0) {
    errors += PrintMaxRateStream(backend_name, *local, instances, inline_daemon->address(),
                                 requests, stream_frames);
    errors += PrintMaxRateStream(backend_name + " (Unix socket)", *local, instances,
                                 unix_daemon->address(), requests, stream_frames);
  }
  std::printf("\n");
  echo_server->Shutdown();
  inline_daemon->Shutdown();
  queued_daemon->Shutdown();
  unix_daemon->Shutdown();
  std::filesystem::remove_all(socket_dir);
  return errors;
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
  int lean_rounds = 1000;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--requests")) requests = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--lean-rounds")) lean_rounds = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--backend")) backend = argv[i + 1];
    if (!std::strcmp(argv[i], "--n")) n = std::atoi(argv[i + 1]);
  }
  const int workers = 2;  // the reference machine's cores
  const int lean_errors = lean_rounds > 0 ? LeanPath(lean_rounds, requests) : 0;
  if (lean_errors > 0) std::fprintf(stderr, "lean path: %d errors\n", lean_errors);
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
  BareEcho echo_service;
  std::string echo_address;
  std::unique_ptr<grpc::Server> echo_server = StartBareEcho(echo_service, echo_address);
  int paced_errors = 0;
  if (requests > 0) {
    std::printf("\n");
    PrintPacedStreams(backend, *local, instances, daemon->address(), echo_address, wire,
                      &paced_errors);
    paced_errors +=
        PrintMaxRateStream(backend, *local, instances, daemon->address(), wire, requests);
  }
  echo_server->Shutdown();
  daemon->Shutdown();
  return (lean_errors + paced_errors + u64.errors + u64.lost + u8.errors + u8.lost + s8.errors +
          s8.lost) == 0
             ? 0
             : 1;
}
