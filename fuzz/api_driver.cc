#include "fuzz/api_driver.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include <google/protobuf/stubs/logging.h>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "backends/registry.h"
#include "base/mutex.h"
#include "fuzz/fuzz_checks.h"
#include "sim/default_scene.h"
#include "tests/random_spose_model.h"

namespace neuropose::fuzz {
namespace {

constexpr char kService[] = "/neuropose.v1.PoseService/";

grpc::ByteBuffer BufferOf(const std::string& bytes) {
  grpc::Slice slice(bytes);
  return grpc::ByteBuffer(&slice, 1);
}

std::string BytesOf(const grpc::ByteBuffer& buffer) {
  std::vector<grpc::Slice> slices;
  std::string out;
  if (!buffer.Dump(&slices).ok()) return out;
  for (const grpc::Slice& s : slices)
    out.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return out;
}

// Tiny NeuroPnP settings: the code paths of the paper's, at a cost a fuzzer can afford.
backends::BackendConfig Small(backends::BackendConfig config) {
  for (neuropnp::NeuroPnPOptions* options : {&config.neuropnp, &config.loihi2}) {
    options->hypotheses = 2;
    options->inverse_iterations = 2;
    options->gradient_steps = 16;
    options->local_optimization_rounds = 1;
  }
  config.ransac_iterations = 16;
  return config;
}

// One StreamPoses call on the generic stub: writes the script's frames one after another while
// reading every answer, then half-closes or cancels as the script says.
class StreamCall final : public grpc::ClientBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  StreamCall(const ApiCall& call, const server::Daemon& daemon, CallRecord& record)
      : call_(call), daemon_(daemon), record_(record) {}

  void Begin(grpc::GenericStub& stub, grpc::ClientContext& context) {
    context_ = &context;
    stub.PrepareBidiStreamingCall(&context, absl::StrCat(kService, "StreamPoses"), {}, this);
    StartRead(&read_);
    {
      base::MutexLock lock(&mu_);
      WriteNext();
    }
    StartCall();
  }

  bool WaitDone(std::chrono::seconds limit) {
    const absl::Time deadline = absl::Now() + absl::FromChrono(limit);
    base::MutexLock lock(&mu_);
    while (!done_ && !done_cv_.WaitWithDeadline(&mu_, deadline)) {
    }
    return done_;
  }

  void OnWriteDone(bool ok) override {
    base::MutexLock lock(&mu_);
    if (!ok) return;  // the call is over; OnDone says how
    ++record_.frames_written;
    WriteNext();
  }

  void OnWritesDoneDone(bool /*ok*/) override {}

  void OnReadDone(bool ok) override {
    if (!ok) return;
    {
      base::MutexLock lock(&mu_);
      record_.answers.push_back(BytesOf(read_));
      record_.max_stack_bytes =
          std::max(record_.max_stack_bytes, daemon_.stack_memory().total_bytes());
      record_.max_frame_bytes =
          std::max(record_.max_frame_bytes, daemon_.frame_memory().total_bytes());
    }
    StartRead(&read_);
  }

  void OnDone(const grpc::Status& status) override {
    base::MutexLock lock(&mu_);
    record_.status = status;
    done_ = true;
    done_cv_.SignalAll();
  }

 private:
  // The script's next frame, or its half-close or cancel. `record_` is written under mu_ too.
  void WriteNext() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const int next = record_.frames_written;
    if (next == call_.cancel_after ||
        (next == static_cast<int>(call_.messages.size()) && !call_.half_close)) {
      record_.cancelled_by_client = true;
      context_->TryCancel();
      return;
    }
    if (next == static_cast<int>(call_.messages.size())) {
      StartWritesDone();
      return;
    }
    write_ = BufferOf(call_.messages[static_cast<size_t>(next)]);
    StartWrite(&write_);
  }

  const ApiCall& call_;
  const server::Daemon& daemon_;
  CallRecord& record_;
  grpc::ClientContext* context_ = nullptr;
  grpc::ByteBuffer read_;
  grpc::ByteBuffer write_;
  base::Mutex mu_;
  base::CondVar done_cv_;
  bool done_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace

ServiceUnderFuzz& ServiceUnderFuzz::Get() {
  static ServiceUnderFuzz* service = new ServiceUnderFuzz();  // lives as long as the process
  return *service;
}

ServiceUnderFuzz::ServiceUnderFuzz() {
  // Protobuf logs every string field that is not UTF-8, on both sides: noise at fuzzing rates.
  google::protobuf::SetLogHandler(
      [](google::protobuf::LogLevel, const char*, int, const std::string&) {});
  models_root_ =
      (std::filesystem::temp_directory_path() / absl::StrCat("neuropose-api-fuzz-", getpid()))
          .string();
  std::filesystem::remove_all(models_root_);
  absl::StatusOr<std::string> model =
      test_support::WriteRandomSPoseModel(models_root_, kFuzzSensorWidth, kFuzzSensorHeight);
  NEUROPOSE_FUZZ_CHECK(model.ok(),
                       absl::StrCat("writing the test model: ", model.status().ToString()));
  model_landmarks_ = static_cast<int>(sim::DefaultScene().landmarks.size());

  server::DaemonConfig config;
  config.listen = "127.0.0.1:0";
  config.metrics_listen = "";
  config.models_dir = models_root_;
  config.backends = {
      {.name = "cpu", .workers = 1, .settings = "fast"},
      {.name = "loihi2", .workers = 1},
      {.name = "opencv-epnp", .workers = 1, .serves_any = false},
      {.name = "opencv-lm", .workers = 1, .serves_any = false},
  };
  // Every other registered backend too: a request naming a known backend must find it served,
  // so that UNAVAILABLE stays a bug here (the fuzzer learns the names from the registry's
  // messages; "opengv" was answered UNAVAILABLE once it was registered and not served).
  for (const std::string& name : backends::BackendNames()) {
    const bool listed = std::any_of(config.backends.begin(), config.backends.end(),
                                    [&](const auto& pool) { return pool.name == name; });
    if (!listed) config.backends.push_back({.name = name, .workers = 1, .serves_any = false});
  }
  config.stream_max_in_flight = kStreamWindow;
  // Jobs time out only by the client's deadline: a loaded machine must not look like one.
  config.default_timeout_ms = (kHangSeconds + 60) * 1000;
  config.max_stack_mib_per_stream = kStreamBudgetMib;
  config.max_stack_mib_per_client = kClientBudgetMib;
  config.max_frame_mib_per_client = kFrameClientBudgetMib;
  config.max_frame_mib = kFrameTotalBudgetMib;
  absl::StatusOr<std::unique_ptr<server::Daemon>> daemon = server::Daemon::Start(
      config, [](std::string_view name, const backends::BackendConfig& backend_config) {
        return backends::MakeBackend(name, Small(backend_config));
      });
  NEUROPOSE_FUZZ_CHECK(daemon.ok(),
                       absl::StrCat("starting the daemon: ", daemon.status().ToString()));
  daemon_ = *std::move(daemon);
  stub_ = std::make_unique<grpc::GenericStub>(daemon_->InProcessChannel());
  std::filesystem::remove_all(models_root_);  // loaded: the files are no longer needed
}

CallRecord ServiceUnderFuzz::Run(const ApiCall& call) {
  CallRecord record;
  grpc::ClientContext context;
  if (!call.client.empty()) context.AddMetadata("x-neuropose-client", call.client);
  if (call.deadline_ms > 0) {
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::milliseconds(call.deadline_ms));
  }
  const auto limit = std::chrono::seconds(kHangSeconds);
  if (call.method == ApiMethod::kStreamPoses) {
    StreamCall stream(call, *daemon_, record);
    stream.Begin(*stub_, context);
    NEUROPOSE_FUZZ_CHECK(stream.WaitDone(limit),
                         absl::StrCat("StreamPoses still open after ", kHangSeconds, " s (",
                                      record.frames_written, " of ", call.messages.size(),
                                      " frames written, ", record.answers.size(), " answers)"));
    return record;
  }
  const grpc::ByteBuffer request = BufferOf(call.messages.front());
  grpc::ByteBuffer response;
  base::Mutex mu;
  base::CondVar cv;
  bool done = false;
  // gRPC hands `record` to its thread through code TSan cannot see; this empty critical section
  // (the callback takes `mu` too) makes the order visible to it.
  { base::MutexLock lock(&mu); }
  stub_->UnaryCall(&context, absl::StrCat(kService, MethodName(call.method)), {}, &request,
                   &response, [&](grpc::Status status) {
                     base::MutexLock lock(&mu);
                     record.status = std::move(status);
                     done = true;
                     cv.SignalAll();
                   });
  const absl::Time deadline = absl::Now() + absl::FromChrono(limit);
  base::MutexLock lock(&mu);
  while (!done && !cv.WaitWithDeadline(&mu, deadline)) {
  }
  NEUROPOSE_FUZZ_CHECK(
      done, absl::StrCat(MethodName(call.method), " unanswered after ", kHangSeconds, " s"));
  if (record.status.ok()) record.answers.push_back(BytesOf(response));
  return record;
}

bool ServiceUnderFuzz::WaitUntilIdle(double seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (true) {
    bool idle = daemon_->open_streams() == 0 && daemon_->stack_memory().total_bytes() == 0 &&
                daemon_->frame_memory().total_bytes() == 0 && daemon_->queue().queued() == 0;
    for (const scheduler::PoolState& pool : daemon_->queue().Pools()) {
      idle = idle && pool.running == 0;
    }
    if (idle) return true;
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
}

}  // namespace neuropose::fuzz
