// soak_load: mixed load against a neuroposed (or a balancer in front of several) for a fixed
// time, with the daemons' resources and the answers' latency sampled every second. Driven by
// bench/soak.sh, which runs it behind deploy/local/cluster.sh and kills replicas mid-run.
//
//   soak_load --target HOST:PORT --seconds N --out FILE.csv [--pids PID,PID,...]
//
// The load, each kind on its own threads, paced so that two cores are busy but not saturated:
//   unary        SolvePnP of a 20-point problem (30% outliers) on any/cpu/opencv-epnp/loihi2
//   frames       streams of 40 correspondence frames at 20 frames/s
//   events       streams of the built-in scene's events (packed, 10 ms chunks) on `builtin`
//   slow reader  a stream of 16 frames sent at once, its answers read one every 250 ms
//   cancels      unary calls and streams cancelled after a random delay
//   vanishing    a stream on a connection of its own, dropped after 3 frames without a word
// A frame is "lost" when its stream ended OK without answering it, an answer names a frame that
// was not sent, or a correspondence frame is answered twice (an event chunk has 0..n answers); a
// frame of a stream that ended with an error status is counted as failed (the client knows to
// resend it), not lost.
//
// FILE.csv has one row per second: second, then per pid rss_mib, threads, fds, then answers
// ok, errors, lost, p50_ms, p99_ms of the answers completed in that second (latency from the
// frame's send to its answer; the slow reader's answers are counted but have no latency).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "eval/instances.h"
#include "events/event.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "proto/correspondences.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"

ABSL_FLAG(std::string, target, "", "host:port of the daemon or the balancer");
ABSL_FLAG(int, seconds, 1800, "how long to run");
ABSL_FLAG(std::string, out, "soak.csv", "per-second samples");
ABSL_FLAG(std::string, pids, "", "comma-separated pids whose RSS, threads and fds are sampled");
ABSL_FLAG(int, unary_threads, 2, "closed-loop unary clients (each paced to 10 calls/s)");
ABSL_FLAG(int, frame_streams, 2, "concurrent streams of correspondence frames");

namespace neuropose {
namespace {

using Clock = std::chrono::steady_clock;

// Answers completed per second of the run.
class Ledger {
 public:
  explicit Ledger(Clock::time_point start) : start_(start) {}

  // `latency_ms` < 0: counted, but not a latency (a slow reader's answers wait for it).
  void Answer(double latency_ms, bool ok) {
    std::lock_guard lock(mu_);
    Second& s = seconds_[Now()];
    (ok ? s.ok : s.errors) += 1;
    if (latency_ms >= 0) s.latencies_ms.push_back(latency_ms);
  }
  void Lost(int n) {
    if (n <= 0) return;
    std::lock_guard lock(mu_);
    seconds_[Now()].lost += n;
    total_lost_ += n;
  }
  void Failed(int n) {
    std::lock_guard lock(mu_);
    total_failed_ += n;
  }
  void Cancelled() {
    std::lock_guard lock(mu_);
    ++total_cancelled_;
  }
  // A call's final status; the unexpected ones (neither OK nor CANCELLED) are printed with
  // their second, to be matched with the chaos events.
  void Code(const grpc::Status& status) {
    std::lock_guard lock(mu_);
    ++codes_[status.error_code()];
    if (!status.ok() && status.error_code() != grpc::StatusCode::CANCELLED) {
      std::printf("soak_load: t=%d s status %d \"%s\"\n", Now(), status.error_code(),
                  status.error_message().substr(0, 160).c_str());
    }
  }

  struct Second {
    int ok = 0, errors = 0, lost = 0;
    std::vector<double> latencies_ms;
  };
  std::map<int, Second> TakeSeconds() {
    std::lock_guard lock(mu_);
    return seconds_;
  }
  std::string Summary() {
    std::lock_guard lock(mu_);
    std::string codes;
    for (const auto& [code, n] : codes_)
      absl::StrAppend(&codes, codes.empty() ? "" : " ", code, ":", n);
    return absl::StrCat("lost ", total_lost_, ", failed with the stream's status ", total_failed_,
                        ", cancelled by the client ", total_cancelled_, ", codes {", codes, "}");
  }

 private:
  int Now() const {
    return static_cast<int>(std::chrono::duration<double>(Clock::now() - start_).count());
  }
  const Clock::time_point start_;
  std::mutex mu_;
  std::map<int, Second> seconds_;
  std::map<grpc::StatusCode, int> codes_;
  int total_lost_ = 0, total_failed_ = 0, total_cancelled_ = 0;
};

double MsSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

std::shared_ptr<grpc::Channel> NewChannel(const std::string& target, int tag) {
  grpc::ChannelArguments args;
  args.SetInt("soak.connection", tag);  // a distinct arg: a connection of its own
  return grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args);
}

struct Load {
  std::string target;
  Clock::time_point end;
  Ledger* ledger;
  std::vector<v1::SolveRequest> requests;
  std::vector<v1::PoseFrame> event_chunks;  // one pass over the scene, 10 ms each
  bool Running() const { return Clock::now() < end; }
};

void UnaryClient(const Load& load, int index) {
  auto stub = v1::PoseService::NewStub(NewChannel(load.target, index));
  const char* backends[] = {"any", "cpu", "opencv-epnp", "loihi2"};
  std::mt19937 rng(index);
  for (int k = 0; load.Running(); ++k) {
    const auto next = Clock::now() + std::chrono::milliseconds(100);
    v1::SolveRequest request = load.requests[k % load.requests.size()];
    request.mutable_options()->set_backend(backends[k % 4]);
    grpc::ClientContext context;
    context.AddMetadata("x-neuropose-client", absl::StrCat("unary-", index));
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::PoseResult result;
    const auto start = Clock::now();
    const grpc::Status status = stub->SolvePnP(&context, request, &result);
    load.ledger->Code(status);
    load.ledger->Answer(MsSince(start), status.ok() && result.id() == request.id());
    std::this_thread::sleep_until(next);
  }
}

// One stream: writes `frames` (paced `gap` apart) from a thread of its own while reading,
// optionally slowly; counts lost and failed frames.
void OneStream(const Load& load, v1::PoseService::Stub& stub, const std::string& client,
               const std::vector<v1::PoseFrame>& frames, std::chrono::milliseconds gap,
               std::chrono::milliseconds read_pause) {
  grpc::ClientContext context;
  context.AddMetadata("x-neuropose-client", client);
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  auto stream = stub.StreamPoses(&context);
  // Written by the writer, read by the reader: atomics (the daemon orders them, this process
  // does not know it).
  std::vector<std::atomic<int64_t>> sent_ns(frames.size());
  std::atomic<int> written{0};
  std::thread writer([&] {
    for (size_t i = 0; i < frames.size(); ++i) {
      sent_ns[i] = Clock::now().time_since_epoch().count();
      if (!stream->Write(frames[i])) break;
      written.fetch_add(1);
      if (gap.count() > 0) std::this_thread::sleep_for(gap);
    }
    stream->WritesDone();
  });
  // Answers name their frame by sequence (1-based here); an event chunk has 0..n answers.
  const bool events = frames.front().has_events();
  std::vector<int> answers(frames.size() + 1, 0);
  int unknown = 0;
  v1::PoseResult result;
  while (stream->Read(&result)) {
    const uint64_t seq = result.sequence();
    if (seq < 1 || seq > frames.size()) {
      ++unknown;
      continue;
    }
    ++answers[seq];
    const Clock::time_point sent{Clock::duration(sent_ns[seq - 1].load())};
    load.ledger->Answer(read_pause.count() > 0 ? -1.0 : MsSince(sent), result.status().code() == 0);
    if (read_pause.count() > 0) std::this_thread::sleep_for(read_pause);
  }
  writer.join();
  const grpc::Status status = stream->Finish();
  load.ledger->Code(status);
  int unanswered = 0;
  if (!events) {
    for (int i = 1; i <= written.load(); ++i) unanswered += answers[i] == 0 ? 1 : 0;
    // A request frame answered twice is as wrong as one never answered.
    for (size_t i = 1; i < answers.size(); ++i) unknown += std::max(0, answers[i] - 1);
  }
  if (status.ok()) {
    load.ledger->Lost(unanswered + unknown);
  } else {
    load.ledger->Failed(unanswered);
    load.ledger->Lost(unknown);
  }
}

std::vector<v1::PoseFrame> RequestFrames(const Load& load, int n, int offset) {
  std::vector<v1::PoseFrame> frames(n);
  for (int i = 0; i < n; ++i) {
    frames[i].set_sequence(i + 1);
    *frames[i].mutable_request() = load.requests[(i + offset) % load.requests.size()];
    frames[i].mutable_request()->mutable_options()->set_backend(i % 2 == 0 ? "any" : "cpu");
  }
  return frames;
}

void FrameStreams(const Load& load, int index) {
  auto stub = v1::PoseService::NewStub(NewChannel(load.target, 100 + index));
  for (int k = 0; load.Running(); ++k) {
    OneStream(load, *stub, absl::StrCat("frames-", index), RequestFrames(load, 40, k),
              std::chrono::milliseconds(50), std::chrono::milliseconds(0));
  }
}

void EventStreams(const Load& load) {
  auto stub = v1::PoseService::NewStub(NewChannel(load.target, 200));
  while (load.Running()) {
    OneStream(load, *stub, "events", load.event_chunks, std::chrono::milliseconds(10),
              std::chrono::milliseconds(0));
  }
}

void SlowReader(const Load& load) {
  auto stub = v1::PoseService::NewStub(NewChannel(load.target, 300));
  for (int k = 0; load.Running(); ++k) {
    OneStream(load, *stub, "slow-reader", RequestFrames(load, 16, k), std::chrono::milliseconds(0),
              std::chrono::milliseconds(250));
  }
}

// Unary calls and streams cancelled after 0-50 ms, two a second.
void Cancels(const Load& load) {
  auto stub = v1::PoseService::NewStub(NewChannel(load.target, 400));
  std::mt19937 rng(7);
  for (int k = 0; load.Running(); ++k) {
    grpc::ClientContext context;
    context.AddMetadata("x-neuropose-client", "cancels");
    const auto delay = std::chrono::milliseconds(rng() % 50);
    std::thread canceller([&] {
      std::this_thread::sleep_for(delay);
      context.TryCancel();
    });
    if (k % 2 == 0) {
      v1::PoseResult result;
      const grpc::Status status =
          stub->SolvePnP(&context, load.requests[k % load.requests.size()], &result);
      load.ledger->Code(status);
    } else {
      auto stream = stub->StreamPoses(&context);
      for (const v1::PoseFrame& frame : RequestFrames(load, 8, k)) {
        if (!stream->Write(frame)) break;
      }
      v1::PoseResult result;
      while (stream->Read(&result)) {
      }
      load.ledger->Code(stream->Finish());
    }
    canceller.join();
    load.ledger->Cancelled();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}

// A client that vanishes: its own connection, 3 frames, then the connection is dropped.
void Vanishing(const Load& load) {
  for (int k = 0; load.Running(); ++k) {
    {
      auto channel = NewChannel(load.target, 1000 + k);
      auto stub = v1::PoseService::NewStub(channel);
      auto context = std::make_unique<grpc::ClientContext>();
      context->AddMetadata("x-neuropose-client", absl::StrCat("vanishing-", k % 8));
      auto stream = stub->StreamPoses(context.get());
      for (const v1::PoseFrame& frame : RequestFrames(load, 3, k)) stream->Write(frame);
      context->TryCancel();  // what the server sees of a dropped connection: the call ends
      v1::PoseResult result;
      while (stream->Read(&result)) {
      }
      stream->Finish();
    }
    load.ledger->Cancelled();
    std::this_thread::sleep_for(std::chrono::seconds(2));
  }
}

struct ProcessSample {
  double rss_mib = -1;
  int threads = -1;
  int fds = -1;
};

ProcessSample SampleProcess(int pid) {
  ProcessSample s;
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) s.rss_mib = std::stod(line.substr(6)) / 1024.0;
    if (line.rfind("Threads:", 0) == 0) s.threads = std::stoi(line.substr(8));
  }
  std::error_code error;
  int fds = 0;
  for (std::filesystem::directory_iterator it("/proc/" + std::to_string(pid) + "/fd", error), end;
       !error && it != end; it.increment(error)) {
    ++fds;
  }
  if (s.threads >= 0) s.fds = fds;
  return s;
}

// "name x count, ..." of the process's threads (/proc/PID/task/*/comm), so that a change in the
// count says whose threads came or went.
std::string ThreadNames(int pid) {
  std::map<std::string, int> counts;
  std::error_code error;
  for (std::filesystem::directory_iterator it("/proc/" + std::to_string(pid) + "/task", error), end;
       !error && it != end; it.increment(error)) {
    std::ifstream comm(it->path() / "comm");
    std::string name;
    if (std::getline(comm, name)) ++counts[name];
  }
  std::string out;
  for (const auto& [name, count] : counts) {
    absl::StrAppend(&out, out.empty() ? "" : ", ", name, " x", count);
  }
  return out;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

std::vector<v1::PoseFrame> SceneChunks() {
  events::CollectingSink sink;
  const sim::Scene scene = sim::DefaultScene();
  if (!sim::Simulate(scene, {}, sink, [](const sim::TruthRecord&) {}).ok()) return {};
  std::vector<v1::PoseFrame> chunks;
  const int64_t t0 = sink.events.empty() ? 0 : sink.events.front().t_us;
  for (const events::CdEvent& e : sink.events) {
    const size_t chunk = static_cast<size_t>((e.t_us - t0) / 10'000);
    while (chunks.size() <= chunk) {
      v1::PoseFrame frame;
      frame.set_sequence(chunks.size() + 1);
      if (chunks.empty()) {
        frame.mutable_events()->set_model("builtin");
        frame.mutable_events()->set_stride(10);
        frame.mutable_events()->mutable_options()->set_backend("any");
      }
      frame.mutable_events()->mutable_packed();
      chunks.push_back(std::move(frame));
    }
    v1::PackedEvents& p = *chunks[chunk].mutable_events()->mutable_packed();
    p.add_t_us(e.t_us);
    p.add_x(e.x);
    p.add_y(e.y);
    p.add_on(e.polarity != 0);
  }
  return chunks;
}

int Run() {
  const std::string target = absl::GetFlag(FLAGS_target);
  if (target.empty()) {
    std::fprintf(stderr, "soak_load: --target is required\n");
    return 2;
  }
  std::vector<int> pids;
  for (absl::string_view p : absl::StrSplit(absl::GetFlag(FLAGS_pids), ',', absl::SkipEmpty())) {
    int pid = 0;
    if (!absl::SimpleAtoi(p, &pid)) {
      std::fprintf(stderr, "soak_load: --pids: not a pid: %s\n", std::string(p).c_str());
      return 2;
    }
    pids.push_back(pid);
  }
  const auto start = Clock::now();
  Ledger ledger(start);
  Load load{.target = target,
            .end = start + std::chrono::seconds(absl::GetFlag(FLAGS_seconds)),
            .ledger = &ledger};
  for (const eval::PnPInstance& instance : eval::RandomCubeInstances(20, 32, 20261220)) {
    v1::SolveRequest request;
    request.set_id(absl::StrCat("soak-", load.requests.size()));
    *request.mutable_correspondences() = CorrespondencesFromProblem(instance.problem);
    load.requests.push_back(std::move(request));
  }
  load.event_chunks = SceneChunks();
  if (load.event_chunks.empty()) {
    std::fprintf(stderr, "soak_load: the built-in scene gave no events\n");
    return 1;
  }

  std::vector<std::thread> threads;
  for (int i = 0; i < absl::GetFlag(FLAGS_unary_threads); ++i) {
    threads.emplace_back(UnaryClient, std::cref(load), i);
  }
  for (int i = 0; i < absl::GetFlag(FLAGS_frame_streams); ++i) {
    threads.emplace_back(FrameStreams, std::cref(load), i);
  }
  threads.emplace_back(EventStreams, std::cref(load));
  threads.emplace_back(SlowReader, std::cref(load));
  threads.emplace_back(Cancels, std::cref(load));
  threads.emplace_back(Vanishing, std::cref(load));

  std::vector<std::vector<ProcessSample>> samples(pids.size());
  // The first pid's threads by name at the end of the warm-up (5 min, as bench/plot_soak.py's
  // figures) and at the end.
  constexpr int kWarmUpSeconds = 300;
  std::string names_warm, names_end;
  for (int second = 1; load.Running(); ++second) {
    std::this_thread::sleep_until(start + std::chrono::seconds(second));
    for (size_t p = 0; p < pids.size(); ++p) samples[p].push_back(SampleProcess(pids[p]));
    if (second == kWarmUpSeconds && !pids.empty()) names_warm = ThreadNames(pids.front());
  }
  if (!pids.empty()) names_end = ThreadNames(pids.front());
  for (std::thread& t : threads) t.join();

  std::ofstream out(absl::GetFlag(FLAGS_out));
  out << "second";
  for (int pid : pids) out << ",rss_mib_" << pid << ",threads_" << pid << ",fds_" << pid;
  out << ",ok,errors,lost,p50_ms,p99_ms\n";
  std::map<int, Ledger::Second> seconds = ledger.TakeSeconds();
  const size_t rows = samples.empty() ? seconds.size() : samples.front().size();
  // Streams still open at the end finish after the last sample: their answers and losses go
  // into the last row, so that the CSV adds up to the summary.
  if (rows > 0) {
    Ledger::Second& last = seconds[static_cast<int>(rows) - 1];
    for (auto it = seconds.upper_bound(static_cast<int>(rows) - 1); it != seconds.end();) {
      last.ok += it->second.ok;
      last.errors += it->second.errors;
      last.lost += it->second.lost;
      it = seconds.erase(it);
    }
  }
  for (size_t s = 0; s < rows; ++s) {
    out << s + 1;
    for (const auto& process : samples) {
      const ProcessSample& x = process[s];
      out << "," << x.rss_mib << "," << x.threads << "," << x.fds;
    }
    const Ledger::Second& a = seconds[static_cast<int>(s)];
    out << "," << a.ok << "," << a.errors << "," << a.lost << "," << Percentile(a.latencies_ms, 0.5)
        << "," << Percentile(a.latencies_ms, 0.99) << "\n";
  }
  out.close();
  if (!out) {
    std::fprintf(stderr, "soak_load: cannot write %s\n", absl::GetFlag(FLAGS_out).c_str());
    return 1;
  }
  std::printf("soak_load: %zu s; %s\n", rows, ledger.Summary().c_str());
  if (!pids.empty()) {
    std::printf("threads of %d at %d s: %s\nthreads of %d at the end: %s\n", pids.front(),
                kWarmUpSeconds, names_warm.empty() ? "(run shorter)" : names_warm.c_str(),
                pids.front(), names_end.c_str());
  }
  return 0;
}

}  // namespace
}  // namespace neuropose

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  return neuropose::Run();
}
