// The CLI's commands against a running neuroposed: solve --server, stream, health, backends.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <thread>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "cli/demo_frames.h"
#include "cli/problem_json.h"
#include "cli/service_client.h"
#include "events/event_file.h"
#include "io/line_reader.h"

ABSL_DECLARE_FLAG(std::string, input);
ABSL_DECLARE_FLAG(bool, track);
ABSL_DECLARE_FLAG(double, threshold);
ABSL_DECLARE_FLAG(uint64_t, seed);
ABSL_DECLARE_FLAG(std::string, events);
ABSL_DECLARE_FLAG(std::string, model);
ABSL_DECLARE_FLAG(int, stride);
ABSL_FLAG(bool, realtime, false,
          "stream --events: send events no faster than their timestamps (a live camera)");
ABSL_FLAG(int, demo_frames, 0,
          "stream: send this many frames of the built-in scene instead of --input");
ABSL_FLAG(std::string, health_service, "",
          "health: the service to check; \"\" for the whole daemon");

namespace neuropose::cli {
namespace {

std::string Message(const absl::Status& status) { return std::string(status.message()); }

nlohmann::json RpcErrorLine(const nlohmann::json& id, const absl::Status& status) {
  return {{"id", id},
          {"ok", false},
          {"code", static_cast<int>(status.code())},
          {"error", Message(status)}};
}

// The client of --server, or null after saying why on stderr.
std::unique_ptr<client::Client> Connect(const char* command) {
  absl::StatusOr<std::unique_ptr<client::Client>> connected = ConnectFromFlags();
  if (!connected.ok()) {
    std::fprintf(stderr, "neuropose %s: %s\n", command, Message(connected.status()).c_str());
    return nullptr;
  }
  return *std::move(connected);
}

// The input stream of --input, or stdin; null with a message when the file cannot be read.
std::istream* OpenInput(std::unique_ptr<std::ifstream>& file, const char* command) {
  const std::string path = absl::GetFlag(FLAGS_input);
  if (path.empty()) return &std::cin;
  absl::StatusOr<std::unique_ptr<std::ifstream>> opened = io::OpenInputFile(path);
  if (!opened.ok()) {
    std::fprintf(stderr, "neuropose %s: %s\n", command,
                 std::string(opened.status().message()).c_str());
    return nullptr;
  }
  file = *std::move(opened);
  return file.get();
}

bool Blank(const std::string& line) { return line.find_first_not_of(" \t\r") == std::string::npos; }

}  // namespace

int RunRemoteSolve() {
  if (absl::GetFlag(FLAGS_track)) {
    std::fprintf(stderr,
                 "neuropose solve: --track with --server needs a stream: use neuropose stream "
                 "--track (the daemon keeps the track's state per stream)\n");
    return kExitUsage;
  }
  std::unique_ptr<client::Client> service = Connect("solve");
  if (service == nullptr) return kExitUsage;
  std::unique_ptr<std::ifstream> file;
  std::istream* in = OpenInput(file, "solve");
  if (in == nullptr) return kExitUsage;
  const client::SolveOptions options = SolveOptionsFromFlags();
  const double threshold = absl::GetFlag(FLAGS_threshold);
  int failures = 0;
  int unavailable = 0;
  io::LineReader lines(*in);
  std::string line;
  while (lines.Next(line)) {
    if (Blank(line)) continue;
    const nlohmann::json doc = ParseLine(line);
    const nlohmann::json id = IdOf(doc);
    absl::StatusOr<geometry::PnPProblem> problem = ParseProblem(doc, threshold);
    nlohmann::json out;
    if (!problem.ok()) {
      out = ErrorToJson(id, problem.status());
    } else {
      absl::StatusOr<client::Result> result = service->Solve(ToClientProblem(*problem), options);
      if (result.ok()) {
        out = ResultLine(result->message);
        out.erase("sequence");
      } else {
        out = RpcErrorLine(id, result.status());
        unavailable += result.status().code() == absl::StatusCode::kUnavailable;
      }
    }
    failures += !out.value("ok", false);
    std::cout << out.dump() << "\n" << std::flush;
  }
  if (!lines.status().ok()) {
    std::fprintf(stderr, "neuropose solve: %s\n", std::string(lines.status().message()).c_str());
    return kExitUsage;
  }
  if (unavailable > 0) return kExitUnavailable;  // daemon not reached (docs/cli.md, "Exit codes")
  return failures == 0 ? kExitOk : kExitSomeFailed;
}

// Sends a recording as event chunks: decoded here and packed, a chunk per frame of events
// (10 ms of event time) or per 32,768 events, whichever comes first; with --realtime each chunk
// leaves when the wall clock since the first event reaches its last event's time. Returns
// false when the stream broke (Write failed) or the file did not decode (`error` says why).
class EventChunkSender final : public events::EventSink {
 public:
  using Write = std::function<bool(std::span<const client::Event>)>;
  explicit EventChunkSender(Write write) : write_(std::move(write)) {}

  void OnEvents(std::span<const events::CdEvent> events) override {
    for (const events::CdEvent& e : events) {
      if (broken_) return;
      if (!started_) {
        started_ = true;
        first_t_us_ = e.t_us;
        chunk_end_us_ = e.t_us + kChunkUs;
        wall_start_ = std::chrono::steady_clock::now();
      }
      if (e.t_us >= chunk_end_us_ || static_cast<int>(chunk_.size()) >= kChunkEvents) {
        Send();
        chunk_end_us_ = std::max(chunk_end_us_ + kChunkUs, e.t_us + 1);
      }
      chunk_.push_back({.t_us = e.t_us, .x = e.x, .y = e.y, .on = e.polarity != 0});
    }
  }
  void OnTriggers(std::span<const events::TriggerEvent>) override {}  // not sent
  bool Finish() {
    if (!chunk_.empty()) Send();
    return !broken_;
  }

 private:
  static constexpr int64_t kChunkUs = 10'000;
  static constexpr int kChunkEvents = 32'768;

  void Send() {
    if (broken_ || chunk_.empty()) return;
    if (absl::GetFlag(FLAGS_realtime)) {
      std::this_thread::sleep_until(wall_start_ +
                                    std::chrono::microseconds(chunk_.back().t_us - first_t_us_));
    }
    broken_ = !write_(chunk_);
    chunk_.clear();
  }

  Write write_;
  std::vector<client::Event> chunk_;
  bool started_ = false, broken_ = false;
  int64_t first_t_us_ = 0, chunk_end_us_ = 0;
  std::chrono::steady_clock::time_point wall_start_;
};

namespace {

// The answers of a stream as they come: one JSON line each on stdout, tallied for the
// one-line summary on stderr. Thread-safe: the writer prints its own refusals too.
class StreamTally {
 public:
  void Print(const nlohmann::json& line) {
    std::lock_guard lock(mu_);
    ++answered_;
    if (line.value("ok", false)) {
      ++by_backend_[line.value("backend", "")];
      queue_ms_ += line.value("queue_ms", 0.0);
      compute_ms_ += line.value("time_ms", 0.0);
      if (auto energy = line.find("energy"); energy != line.end()) {
        joules_ += energy->value("joules", 0.0);
        energy_sources_.insert(energy->value("source", ""));
      }
    } else if (line.contains("stack") &&
               (line.value("code", 0) == 5 || line.value("code", 0) == 9)) {
      ++unposed_;  // a stack without a pose (no events, too few landmarks): not a failure
    } else {
      ++failures_;
    }
    std::cout << line.dump() << "\n" << std::flush;
  }

  // An error of the input itself (not an answer), on stderr.
  void InputError(const absl::Status& status) {
    std::lock_guard lock(mu_);
    std::fprintf(stderr, "neuropose stream: %s\n", std::string(status.message()).c_str());
  }

  // A one-line summary for people; stdout stays JSON Lines for programs.
  void PrintSummary() {
    std::lock_guard lock(mu_);
    const int solved = answered_ - failures_ - unposed_;
    std::string backends_used;
    for (const auto& [name, count] : by_backend_) {
      backends_used += (backends_used.empty() ? "" : ", ") + name + " " + std::to_string(count);
    }
    std::string sources;
    for (const std::string& source : energy_sources_) {
      sources += (sources.empty() ? "" : "+") + source;
    }
    std::fprintf(stderr,
                 "neuropose stream: %d answered, %d ok, %d without a pose, %d failed; backends: "
                 "%s; mean queue %.2f ms, mean compute %.2f ms; energy %.4g J (%s)\n",
                 answered_, solved, unposed_, failures_,
                 backends_used.empty() ? "-" : backends_used.c_str(),
                 solved ? queue_ms_ / solved : 0.0, solved ? compute_ms_ / solved : 0.0, joules_,
                 sources.empty() ? "-" : sources.c_str());
  }

  int failures() {
    std::lock_guard lock(mu_);
    return failures_;
  }

 private:
  std::mutex mu_;
  int failures_ = 0, unposed_ = 0, answered_ = 0;
  std::map<std::string, int> by_backend_;
  double queue_ms_ = 0, compute_ms_ = 0, joules_ = 0;
  std::set<std::string> energy_sources_;
};

// A recording of another sensor size than the model's is refused here, as `pose` refuses it
// (the daemon would drop the events off the model's sensor one by one). A daemon that does not
// list its models is not asked again: the stream then says what it thinks.
absl::Status CheckRecordingAgainstServedModel(client::Client& service,
                                              const std::string& events_path,
                                              const events::FileHeaderInfo& header) {
  if (!header.sensor.known()) return absl::OkStatus();
  const absl::StatusOr<v1::ListModelsResponse> models = service.ListModels();
  if (!models.ok()) return absl::OkStatus();
  for (const v1::ModelInfo& model : models->models()) {
    if (model.name() != absl::GetFlag(FLAGS_model)) continue;
    if (static_cast<int>(model.sensor_width()) != header.sensor.width ||
        static_cast<int>(model.sensor_height()) != header.sensor.height) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s is %dx%d; model %s was trained for %ux%u", events_path, header.sensor.width,
          header.sensor.height, model.name(), model.sensor_width(), model.sensor_height()));
    }
  }
  return absl::OkStatus();
}

// The writer's side: the recording's chunks, the demo frames or the input's problems, then
// WritesDone. It blocks in Write while the daemon has no room: flow control paces the input.
// False when the input itself could not be read to its end.
bool WriteFrames(client::PoseStream& stream, const std::string& events_path, int demo_frames,
                 std::istream* in, StreamTally& tally) {
  bool input_ok = true;
  // A problem the library refuses before sending is answered here, when it is refused (before
  // the answers still on their way to frames sent earlier).
  auto send = [&](const geometry::PnPProblem& problem, std::optional<int64_t> t_us) {
    client::Problem frame = ToClientProblem(problem);
    frame.t_us = t_us;
    const absl::StatusOr<uint64_t> sent = stream.Send(frame);
    if (sent.ok()) return true;
    if (sent.status().code() == absl::StatusCode::kFailedPrecondition) return false;  // ended
    tally.Print(ErrorToJson(
        problem.id.empty() ? nlohmann::json(nullptr) : nlohmann::json(problem.id), sent.status()));
    return true;
  };
  if (!events_path.empty()) {
    EventChunkSender sender(
        [&](std::span<const client::Event> chunk) { return stream.SendEvents(chunk).ok(); });
    absl::StatusOr<events::DecodedFile> decoded = events::DecodeFile(events_path, sender);
    sender.Finish();
    if (!decoded.ok()) {
      tally.InputError(decoded.status());
      input_ok = false;
    }
  } else if (demo_frames > 0) {
    for (const geometry::PnPProblem& problem : DemoFrames(demo_frames, absl::GetFlag(FLAGS_seed))) {
      if (!send(problem, std::nullopt)) break;
    }
  } else {
    const double threshold = absl::GetFlag(FLAGS_threshold);
    io::LineReader lines(*in);
    std::string line;
    while (lines.Next(line)) {
      if (Blank(line)) continue;
      const nlohmann::json doc = ParseLine(line);
      absl::StatusOr<geometry::PnPProblem> problem = ParseProblem(doc, threshold);
      absl::StatusOr<std::optional<int64_t>> t_us =
          problem.ok() ? FrameTimeOf(doc) : absl::StatusOr<std::optional<int64_t>>(std::nullopt);
      if (!problem.ok() || !t_us.ok()) {
        tally.Print(ErrorToJson(IdOf(doc), problem.ok() ? t_us.status() : problem.status()));
        continue;
      }
      if (!send(*problem, *t_us)) break;
    }
    if (!lines.status().ok()) {
      tally.InputError(lines.status());
      input_ok = false;
    }
  }
  stream.CloseSend().IgnoreError();
  return input_ok;
}

}  // namespace

int RunStream(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::fprintf(stderr, "neuropose stream: unexpected argument '%s'\n", args.front().c_str());
    return kExitUsage;
  }
  std::unique_ptr<client::Client> service = Connect("stream");
  if (service == nullptr) return kExitUsage;
  const int demo_frames = absl::GetFlag(FLAGS_demo_frames);
  const std::string events_path = absl::GetFlag(FLAGS_events);
  // Fail early, with the file's name, rather than after the stream is open.
  std::optional<events::FileHeaderInfo> header;
  if (!events_path.empty()) {
    absl::StatusOr<events::FileHeaderInfo> read = events::ReadFileHeader(events_path);
    if (!read.ok()) {
      std::fprintf(stderr, "neuropose stream: %s\n", std::string(read.status().message()).c_str());
      return kExitUsage;
    }
    header = *read;
  }
  std::unique_ptr<std::ifstream> file;
  std::istream* in = nullptr;
  if (demo_frames <= 0 && events_path.empty()) {
    in = OpenInput(file, "stream");
    if (in == nullptr) return kExitUsage;
  }
  if (header.has_value()) {
    if (absl::Status fits = CheckRecordingAgainstServedModel(*service, events_path, *header);
        !fits.ok()) {
      std::fprintf(stderr, "neuropose stream: %s\n", std::string(fits.message()).c_str());
      return kExitUsage;
    }
  }
  absl::StatusOr<std::unique_ptr<client::PoseStream>> opened = service->OpenStream(
      {.solve = SolveOptionsFromFlags(),
       .model = absl::GetFlag(FLAGS_model),
       .stride = static_cast<uint32_t>(std::max(1, absl::GetFlag(FLAGS_stride)))});
  if (!opened.ok()) {
    std::fprintf(stderr, "neuropose stream: %s\n", Message(opened.status()).c_str());
    return kExitUsage;
  }
  client::PoseStream& stream = **opened;
  StreamTally tally;
  bool input_ok = true;
  std::atomic<bool> writer_done{false};
  std::thread writer([&] {
    input_ok = WriteFrames(stream, events_path, demo_frames, in, tally);
    writer_done = true;
  });
  while (std::optional<client::Result> result = stream.Read())
    tally.Print(ResultLine(result->message));
  const absl::Status status = stream.Finish();
  if (!status.ok()) {
    // The daemon ended the stream early (deadline, auth, drain): the writer may be blocked on
    // input that never comes (a terminal, a camera's pipe). Say so and go, without it.
    for (int i = 0; i < 20 && !writer_done; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    tally.PrintSummary();
    std::fprintf(stderr, "neuropose stream: %s\n", Message(status).c_str());
    const int code =
        status.code() == absl::StatusCode::kUnavailable ? kExitUnavailable : kExitSomeFailed;
    if (!writer_done) {
      std::fflush(stdout);
      std::fflush(stderr);
      std::_Exit(code);
    }
    writer.join();
    return code;
  }
  writer.join();
  tally.PrintSummary();
  if (!input_ok) return kExitUsage;
  return tally.failures() == 0 ? kExitOk : kExitSomeFailed;
}

int RunHealth(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::fprintf(stderr, "neuropose health: unexpected argument '%s'\n", args.front().c_str());
    return kExitUsage;
  }
  std::unique_ptr<client::Client> service = Connect("health");
  if (service == nullptr) return kExitUsage;
  const absl::StatusOr<client::ServingStatus> state =
      service->Health(absl::GetFlag(FLAGS_health_service));
  if (!state.ok()) {
    std::fprintf(stderr, "neuropose health: %s\n", Message(state.status()).c_str());
    return kExitUnavailable;
  }
  std::printf("%s\n", std::string(client::ServingStatusName(*state)).c_str());
  return *state == client::ServingStatus::kServing ? kExitOk : kExitUnavailable;
}

int RunBackends(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::fprintf(stderr, "neuropose backends: unexpected argument '%s'\n", args.front().c_str());
    return kExitUsage;
  }
  std::unique_ptr<client::Client> service = Connect("backends");
  if (service == nullptr) return kExitUsage;
  const absl::StatusOr<v1::ListBackendsResponse> response = service->ListBackends();
  if (!response.ok()) {
    std::fprintf(stderr, "neuropose backends: %s\n", Message(response.status()).c_str());
    return kExitUnavailable;
  }
  std::printf("%-12s %-26s %8s %5s %6s %-9s %s\n", "backend", "kind", "capacity", "busy", "queued",
              "state", "settings");
  for (const v1::BackendInfo& info : response->backends()) {
    const std::string state = v1::BackendInfo::State_Name(info.state());
    std::printf("%-12s %-26s %8u %5u %6u %-9s %s\n", info.name().c_str(), info.kind().c_str(),
                info.capacity(), info.busy(), info.queue_depth(), state.c_str(),
                info.settings().c_str());
  }
  return kExitOk;
}

}  // namespace neuropose::cli
