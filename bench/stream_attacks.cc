// stream_attacks ADDRESS PID [MODEL]: the hostile event streams of issue 19 against a running
// neuroposed (PID, for its CPU time and memory from /proc), with figures for its targets:
//   time jump   one packed chunk of two events 4.6e18 us apart: the daemon's CPU time for it,
//               less that of the same chunk with the events 1 s apart
//   tiny chunks four streams, each chunk 33 events one frame apart (every chunk completes 33
//               stacks): the daemon's RSS growth at its peak and after
//   spread      one client opens its 32 streams (streams.max_streams_per_client), each sending
//               2·J frames with an event on every page of the stacker's frame buffer, and keeps
//               them open: how many were admitted (the frame budgets), the RSS peak
//   health      the slowest grpc.health.v1 answer while the attacks run
// Not a Google Benchmark: the figures are about another process.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "grpc/health/v1/health.grpc.pb.h"
#include "neuropose/v1/pose_service.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;

// CPU time of every thread of `pid`, in seconds, at nanosecond resolution (each task's
// schedstat): /proc/PID/stat counts clock ticks of 10 ms, too coarse for one chunk.
double PreciseCpuSeconds(int pid) {
  const std::string tasks = "/proc/" + std::to_string(pid) + "/task";
  double total = 0;
  std::error_code error;
  for (std::filesystem::directory_iterator it(tasks, error), end; !error && it != end;
       it.increment(error)) {
    std::ifstream schedstat(it->path() / "schedstat");
    double ns = 0;
    if (schedstat >> ns) total += ns * 1e-9;
  }
  return total;
}

// VmRSS of `pid`, in MiB.
double RssMiB(int pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0;
}

// The highest VmRSS of `pid`, sampled every 5 ms from construction to Stop.
class RssPeak {
 public:
  explicit RssPeak(int pid) : pid_(pid), peak_(RssMiB(pid)), sampler_([this] { Sample(); }) {}
  ~RssPeak() { Stop(); }
  double Stop() {
    sampling_ = false;
    if (sampler_.joinable()) sampler_.join();
    return peak_;
  }

 private:
  void Sample() {
    while (sampling_) {
      peak_ = std::max(peak_.load(), RssMiB(pid_));
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  const int pid_;
  std::atomic<double> peak_;
  std::atomic<bool> sampling_{true};
  std::thread sampler_;
};

neuropose::v1::PoseFrame Packed(uint64_t sequence, const std::string& model,
                                const std::vector<int64_t>& times) {
  neuropose::v1::PoseFrame frame;
  frame.set_sequence(sequence);
  frame.mutable_events()->set_model(model);
  frame.mutable_events()->mutable_options()->set_backend("cpu");
  neuropose::v1::PackedEvents& p = *frame.mutable_events()->mutable_packed();
  for (size_t i = 0; i < times.size(); ++i) {
    p.add_t_us(times[i]);
    p.add_x(static_cast<uint32_t>(10 + i % 100));
    p.add_y(20);
    p.add_on(true);
  }
  return frame;
}

// Sends `frames` on one stream and reads every answer; the answers' count.
int Stream(neuropose::v1::PoseService::Stub& stub,
           const std::vector<neuropose::v1::PoseFrame>& frames, const std::string& client) {
  grpc::ClientContext context;
  context.AddMetadata("x-neuropose-client", client);
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
  auto stream = stub.StreamPoses(&context);
  std::thread writer([&] {
    for (const auto& frame : frames) {
      if (!stream->Write(frame)) break;
    }
    stream->WritesDone();
  });
  int answers = 0;
  neuropose::v1::PoseResult result;
  while (stream->Read(&result)) ++answers;
  writer.join();
  stream->Finish();
  return answers;
}

// Time jump: a stream of two events 4.6e18 us apart against one of two events 1 s apart. Both
// complete one stack with events (SPose and a solve) and a quiet run; the difference is what
// the jump itself costs. Interleaved, 20 of each, after one of each to warm up.
void MeasureTimeJump(neuropose::v1::PoseService::Stub& stub, int pid, const std::string& model) {
  Stream(stub, {Packed(1, model, {0, 1'000'000})}, "jump");
  Stream(stub, {Packed(1, model, {0, 4'600'000'000'000'000'000})}, "jump");
  double jump_cpu = 0, step_cpu = 0, jump_wall_ms = 0;
  int jump_answers = 0;
  constexpr int kRepeats = 20;
  for (int r = 0; r < kRepeats; ++r) {
    double before = PreciseCpuSeconds(pid);
    Stream(stub, {Packed(1, model, {0, 1'000'000})}, "jump");
    step_cpu += PreciseCpuSeconds(pid) - before;
    before = PreciseCpuSeconds(pid);
    const auto start = Clock::now();
    jump_answers += Stream(stub, {Packed(1, model, {0, 4'600'000'000'000'000'000})}, "jump");
    jump_wall_ms += std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    jump_cpu += PreciseCpuSeconds(pid) - before;
  }
  std::printf(
      "time jump: %.1f answers, %.1f ms wall per stream; daemon CPU per stream %.2f ms with the "
      "4.6e18 us jump, %.2f ms with a 1 s step (both: one stack's SPose and solve): the jump "
      "costs %+.3f ms\n",
      static_cast<double>(jump_answers) / kRepeats, jump_wall_ms / kRepeats,
      jump_cpu / kRepeats * 1e3, step_cpu / kRepeats * 1e3, (jump_cpu - step_cpu) / kRepeats * 1e3);
}

// Tiny chunks: 4 streams x 20 chunks of 33 events, one frame (10 ms) apart; twice, since
// the first round also builds the model's executors and the workers' stack buffers.
void MeasureTinyChunks(neuropose::v1::PoseService::Stub& stub, int pid, const std::string& model) {
  for (int round = 1; round <= 2; ++round) {
    const double rss_before = RssMiB(pid);
    RssPeak rss_peak(pid);
    std::vector<std::thread> streams;
    std::atomic<int> tiny_answers{0};
    for (int s = 0; s < 4; ++s) {
      streams.emplace_back([&, s] {
        std::vector<neuropose::v1::PoseFrame> frames;
        int64_t t = 0;
        for (int c = 0; c < 20; ++c) {
          std::vector<int64_t> times;
          for (int k = 0; k < 33; ++k, t += 10'000) times.push_back(t);
          frames.push_back(Packed(static_cast<uint64_t>(c + 1), model, times));
        }
        tiny_answers += Stream(stub, frames, "tiny-" + std::to_string(s));
      });
    }
    for (std::thread& t : streams) t.join();
    const double peak = rss_peak.Stop();
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const double rss_after = RssMiB(pid);
    std::printf(
        "tiny chunks, round %d: %d answers over 4 streams; daemon RSS %.1f MiB before, "
        "peak +%.1f MiB, %+.1f MiB after\n",
        round, tiny_answers.load(), rss_before, peak - rss_before, rss_after - rss_before);
  }
}

// Spread: one client's 32 streams, each touching every page of its frames (2·J frames, one
// event per 1024 floats of each), held open together. Before the frame budgets every stream
// was admitted and held 2·J·2·H·W floats (74 MB at 1280 x 720).
void MeasureSpreadStreams(neuropose::v1::PoseService::Stub& stub, int pid,
                          const std::string& model) {
  grpc::ClientContext list_context;
  neuropose::v1::ListModelsRequest list_request;
  neuropose::v1::ListModelsResponse models;
  if (!stub.ListModels(&list_context, list_request, &models).ok()) return;
  const auto found = std::find_if(models.models().begin(), models.models().end(),
                                  [&](const auto& m) { return m.name() == model; });
  if (found == models.models().end()) return;
  const int64_t width = found->sensor_width(), height = found->sensor_height();
  const int64_t frame_us = found->frame_us(), frames = 2 * int64_t{found->frames()};
  neuropose::v1::PoseFrame spread = Packed(1, model, {});
  neuropose::v1::PackedEvents& p = *spread.mutable_events()->mutable_packed();
  for (int64_t f = 0; f < frames + 1; ++f) {
    for (int64_t cell = 0; cell < 2 * width * height; cell += 1024) {
      p.add_t_us(f * frame_us);
      p.add_x(static_cast<uint32_t>(cell % (width * height) % width));
      p.add_y(static_cast<uint32_t>(cell % (width * height) / width));
      p.add_on(cell >= width * height);
    }
  }
  constexpr int kStreams = 32;
  const double rss_before = RssMiB(pid);
  RssPeak rss_peak(pid);
  struct Open {
    grpc::ClientContext context;
    std::unique_ptr<grpc::ClientReaderWriter<neuropose::v1::PoseFrame, neuropose::v1::PoseResult>>
        stream;
  };
  std::vector<std::unique_ptr<Open>> open;
  for (int s = 0; s < kStreams; ++s) {
    auto o = std::make_unique<Open>();
    o->context.AddMetadata("x-neuropose-client", "spread");
    o->context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
    o->stream = stub.StreamPoses(&o->context);
    o->stream->Write(spread);
    open.push_back(std::move(o));
  }
  // Every stream answers its chunk: stacks with poses, or its refusal.
  int admitted = 0, refused = 0;
  for (auto& o : open) {
    neuropose::v1::PoseResult result;
    if (!o->stream->Read(&result)) continue;
    if (result.status().message().find("max_frame_mib") != std::string::npos) {
      ++refused;
    } else {
      ++admitted;
    }
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const double rss_held = RssMiB(pid);
  for (auto& o : open) {
    o->stream->WritesDone();
    neuropose::v1::PoseResult ignored;
    while (o->stream->Read(&ignored)) {
    }
    o->stream->Finish();
  }
  const double peak = rss_peak.Stop();
  std::printf(
      "spread: %d streams of one client, %lld events each; %d admitted, %d refused by a frame "
      "budget; daemon RSS %.1f MiB before, +%.1f MiB with all open, peak +%.1f MiB\n",
      kStreams, static_cast<long long>(p.t_us_size()), admitted, refused, rss_before,
      rss_held - rss_before, peak - rss_before);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: stream_attacks ADDRESS PID [MODEL (builtin)]\n");
    return 1;
  }
  const std::string address = argv[1];
  const int pid = std::stoi(argv[2]);
  const std::string model = argc > 3 ? argv[3] : "builtin";
  auto channel = grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
  auto stub = neuropose::v1::PoseService::NewStub(channel);
  // Health on a connection of its own, as a prober's would be (the attacks' streams share
  // theirs, whose reads a chunk's work holds up).
  grpc::ChannelArguments own_connection;
  own_connection.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto health = grpc::health::v1::Health::NewStub(
      grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), own_connection));

  std::atomic<bool> done{false};
  std::atomic<double> slowest_ms{0};
  std::atomic<int> health_failures{0};
  std::thread prober([&] {
    while (!done) {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
      grpc::health::v1::HealthCheckRequest request;
      grpc::health::v1::HealthCheckResponse response;
      const auto start = Clock::now();
      if (!health->Check(&context, request, &response).ok()) ++health_failures;
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
      if (ms > slowest_ms) slowest_ms = ms;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });

  // The slowest health answer during each attack, then over all.
  double slowest_all = 0;
  const auto report = [&](const char* attack) {
    std::printf("health during %s: slowest answer %.1f ms\n", attack, slowest_ms.load());
    slowest_all = std::max(slowest_all, slowest_ms.exchange(0));
  };
  MeasureTimeJump(*stub, pid, model);
  report("time jump");
  MeasureTinyChunks(*stub, pid, model);
  report("tiny chunks");
  MeasureSpreadStreams(*stub, pid, model);
  report("spread");
  done = true;
  prober.join();
  std::printf("health: slowest answer %.1f ms, %d failed\n",
              std::max(slowest_all, slowest_ms.load()), health_failures.load());
  return 0;
}
