// What a hostile or broken client can send neuroposed, on a real daemon on loopback: event times
// far apart or out of range, chunks that complete many stacks, bytes that are not protobuf,
// frames with both inputs, idle streams, one client opening every stream, half-sent HTTP
// requests to /metrics. Each must get a clear answer and leave the daemon serving others. And
// what a broken backend does: one that runs past its deadline, or throws.
// GCC 12 flags gRPC 1.51's inlined async-call setup (call_op_set.h) as a possible null
// dereference; the generic stub that sends undecodable bytes needs that setup.
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "base/status_macros.h"
#include "events/event_stack.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "pipeline/pose_model.h"
#include "proto/correspondences.h"
#include "server/daemon.h"
#include "tests/run_command.h"
#include "tests/temp_path.h"
#include "tests/test_scenes.h"
#include "tests/test_spose_model.h"
#include "tests/time_scale.h"

namespace neuropose::server {
namespace {

using v1::PoseService;

class StreamHardeningTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(test_support::ProcessTempPath("stream_hardening_models"));
    std::filesystem::remove_all(*root_);
    test_support::WriteTestModel(*root_);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*root_);
    delete root_;
  }

  static DaemonConfig Config() {
    DaemonConfig config;
    config.listen = "127.0.0.1:0";
    config.metrics_listen = "";
    config.models_dir = *root_;
    config.backends = {{.name = "cpu", .workers = 2, .settings = "halting"}};
    return config;
  }
  void Start(const DaemonConfig& config) {
    absl::StatusOr<std::unique_ptr<Daemon>> daemon = Daemon::Start(config);
    ASSERT_TRUE(daemon.ok()) << daemon.status();
    daemon_ = *std::move(daemon);
    channel_ = grpc::CreateChannel(daemon_->address(), grpc::InsecureChannelCredentials());
    stub_ = PoseService::NewStub(channel_);
  }

  struct StreamRun {
    std::vector<v1::PoseResult> results;
    grpc::Status status;
  };
  StreamRun Stream(const std::vector<v1::PoseFrame>& frames, const std::string& client = "",
                   int deadline_s = 60) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(deadline_s));
    if (!client.empty()) context.AddMetadata("x-neuropose-client", client);
    if (stub_ == nullptr) {  // Start failed, and said why
      ADD_FAILURE() << "no daemon to stream to";
      return {};
    }
    auto stream = stub_->StreamPoses(&context);
    for (const v1::PoseFrame& frame : frames) {
      if (!stream->Write(frame)) break;
    }
    stream->WritesDone();
    StreamRun run;
    v1::PoseResult result;
    while (stream->Read(&result)) run.results.push_back(result);
    run.status = stream->Finish();
    return run;
  }

  // True when health answers SERVING within `ms`.
  bool HealthAnswers(int ms) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(ms));
    v1::ListBackendsRequest request;
    v1::ListBackendsResponse response;
    return stub_->ListBackends(&context, request, &response).ok();
  }

  static v1::PoseFrame Packed(uint64_t sequence, const std::vector<int64_t>& times) {
    v1::PoseFrame frame;
    frame.set_sequence(sequence);
    frame.mutable_events()->set_model("testnet");
    frame.mutable_events()->mutable_options()->set_backend("cpu");
    v1::PackedEvents& packed = *frame.mutable_events()->mutable_packed();
    for (size_t i = 0; i < times.size(); ++i) {
      packed.add_t_us(times[i]);
      packed.add_x(static_cast<uint32_t>(10 + i % 50));
      packed.add_y(20);
      packed.add_on(i % 2 == 0);
    }
    return frame;
  }

  static std::string* root_;
  std::unique_ptr<Daemon> daemon_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<PoseService::Stub> stub_;
};

std::string* StreamHardeningTest::root_ = nullptr;

// Today's fix for the 40-byte stall: empty frames between far-apart events are skipped
// arithmetically, and times past the stacker's range are dropped, so the stream is answered at
// once and its stack times stay ordered.
TEST_F(StreamHardeningTest, FarApartAndOutOfRangeTimesAreAnsweredAtOnce) {
  Start(Config());
  std::atomic<bool> done{false};
  std::atomic<int> health_failures{0};
  std::thread prober([&] {
    while (!done) {
      if (!HealthAnswers(2000)) ++health_failures;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  const StreamRun run = Stream({Packed(1, {0, 4'600'000'000'000'000'000}),
                                Packed(2, {INT64_MAX, INT64_MIN, 4'600'000'000'000'000'100}),
                                Packed(3, {4'600'000'000'000'100'000})},
                               "", 30);
  done = true;
  prober.join();
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  EXPECT_EQ(health_failures.load(), 0);
  // The first event's stack, then one answer for the quiet run up to 4.6e18 us, then the
  // stack of the event at 4.6e18 (completed by the third chunk).
  ASSERT_GE(run.results.size(), 2u);
  int64_t last_start = -1;
  bool saw_quiet_run = false;
  for (const v1::PoseResult& r : run.results) {
    ASSERT_TRUE(r.has_stack());
    EXPECT_GE(r.stack().start_t_us(), 0);
    EXPECT_LT(r.stack().start_t_us(), r.stack().end_t_us());
    EXPECT_GT(r.stack().start_t_us(), last_start);  // in time order
    EXPECT_LE(r.stack().end_t_us(), events::kMaxEventTimeUs + 60'000);
    last_start = r.stack().start_t_us();
    if (r.status().code() == grpc::StatusCode::FAILED_PRECONDITION &&
        r.status().message().find("had no events") != std::string::npos) {
      saw_quiet_run = true;
    }
  }
  EXPECT_TRUE(saw_quiet_run);
}

TEST_F(StreamHardeningTest, ChunkOfOnlyLateEventsSaysTimeWentBack) {
  Start(Config());
  const StreamRun run = Stream({Packed(1, {1'000'000, 1'500'000}), Packed(2, {10, 20, 30})});
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  bool saw = false;
  for (const v1::PoseResult& r : run.results) {
    if (r.status().message().find("time went back") != std::string::npos) {
      EXPECT_EQ(r.status().code(), grpc::StatusCode::FAILED_PRECONDITION);
      EXPECT_EQ(r.sequence(), 2u);
      saw = true;
    }
  }
  EXPECT_TRUE(saw);
}

// A stack over the stream's memory budget, or over all clients', is dropped with
// RESOURCE_EXHAUSTED in band naming that budget; the stream goes on.
TEST_F(StreamHardeningTest, StacksOverTheMemoryBudgetAreRefusedInBand) {
  // One frame in which every pixel of the sensor has an event of both polarities: ~1.4 MB as
  // a sparse stack, over 1 MiB.
  const sim::Scene scene = sim::DefaultScene();
  v1::PoseFrame dense = Packed(1, {});
  v1::PackedEvents& packed = *dense.mutable_events()->mutable_packed();
  for (int y = 0; y < scene.camera.height; ++y) {
    for (int x = 0; x < scene.camera.width; ++x) {
      for (const bool on : {false, true}) {
        packed.add_t_us(1000);
        packed.add_x(static_cast<uint32_t>(x));
        packed.add_y(static_cast<uint32_t>(y));
        packed.add_on(on);
      }
    }
  }
  for (const std::string budget : {"max_stack_mib_per_stream", "max_stack_mib"}) {
    SCOPED_TRACE(budget);
    DaemonConfig config = Config();
    (budget == "max_stack_mib" ? config.max_stack_mib : config.max_stack_mib_per_stream) = 1;
    Start(config);
    const StreamRun run = Stream({dense, Packed(2, {60'000, 60'001})});
    ASSERT_TRUE(run.status.ok()) << run.status.error_message();
    bool saw = false;
    for (const v1::PoseResult& r : run.results) {
      if (r.status().code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
        EXPECT_NE(r.status().message().find("(streams." + budget + ")"), std::string::npos)
            << r.status().message();
        saw = true;
      }
    }
    EXPECT_TRUE(saw);
    daemon_.reset();
  }
}

TEST_F(StreamHardeningTest, FrameWithBothInputsIsRefusedAndTheStreamGoesOn) {
  Start(Config());
  v1::PoseFrame both = Packed(1, {0, 100'000});
  both.mutable_request()->set_id("ignored");
  const StreamRun run = Stream({both, Packed(2, {0, 100'000})});
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  ASSERT_FALSE(run.results.empty());
  EXPECT_EQ(run.results[0].sequence(), 1u);
  EXPECT_EQ(run.results[0].status().code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(run.results[0].status().message().find("not both"), std::string::npos);
  EXPECT_GT(run.results.size(), 1u) << "the frame after the refused one got no answer";
}

// Waits for one completion on `cq`; its ok flag.
bool Await(grpc::CompletionQueue& cq) {
  void* tag = nullptr;
  bool ok = false;
  EXPECT_TRUE(cq.Next(&tag, &ok));
  return ok;
}

grpc::ByteBuffer BytesOf(const std::string& bytes) {
  grpc::Slice slice(bytes);
  return grpc::ByteBuffer(&slice, 1);
}

constexpr char kNotProtobuf[] = "\x07\xff\xff";  // field 0, wire type 7: no message parses

TEST_F(StreamHardeningTest, UndecodableFrameGetsAnInBandErrorAndTheStreamGoesOn) {
  Start(Config());
  v1::PoseFrame probe;
  ASSERT_FALSE(probe.ParseFromString(std::string(kNotProtobuf, 3)));
  grpc::GenericStub generic(channel_);
  grpc::CompletionQueue cq;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto call = generic.PrepareCall(&context, "/neuropose.v1.PoseService/StreamPoses", &cq);
  call->StartCall(nullptr);
  ASSERT_TRUE(Await(cq));
  call->Write(BytesOf(std::string(kNotProtobuf, 3)), nullptr);
  ASSERT_TRUE(Await(cq));
  call->Write(BytesOf(Packed(2, {0, 100'000}).SerializeAsString()), nullptr);
  ASSERT_TRUE(Await(cq));
  call->WritesDone(nullptr);
  ASSERT_TRUE(Await(cq));
  std::vector<v1::PoseResult> results;
  for (;;) {
    grpc::ByteBuffer buffer;
    call->Read(&buffer, nullptr);
    if (!Await(cq)) break;
    std::vector<grpc::Slice> slices;
    ASSERT_TRUE(buffer.Dump(&slices).ok());
    std::string bytes;
    for (const grpc::Slice& s : slices)
      bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
    v1::PoseResult result;
    ASSERT_TRUE(result.ParseFromString(bytes));
    results.push_back(result);
  }
  grpc::Status status;
  call->Finish(&status, nullptr);
  ASSERT_TRUE(Await(cq));
  EXPECT_TRUE(status.ok()) << status.error_message();
  ASSERT_GE(results.size(), 2u);
  EXPECT_EQ(results[0].status().code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(results[0].status().message().find("not a neuropose.v1.PoseFrame"), std::string::npos);
  EXPECT_EQ(results[1].sequence(), 2u) << "the good frame after the bad one was not answered";
}

// Found by the API fuzzer: an error that quotes a client's RAW header line carried its bytes
// into the answer, and a proto3 string that is not UTF-8 makes the whole PoseResult
// unparseable: a typed client's read failed and its stream broke. Messages are now valid UTF-8.
TEST_F(StreamHardeningTest, AnswersQuotingClientBytesStayParseable) {
  Start(Config());
  v1::PoseFrame frame;
  frame.set_sequence(1);
  frame.mutable_events()->set_model("testnet");
  frame.mutable_events()->set_raw(std::string("% evt 2.\xff\xfe\x81\n% end\n", 19));
  v1::PoseFrame next;
  next.set_sequence(2);
  next.mutable_events()->set_raw("more");
  const StreamRun run = Stream({frame, next});
  EXPECT_TRUE(run.status.ok()) << run.status.error_message();
  ASSERT_EQ(run.results.size(), 2u);
  EXPECT_EQ(run.results[0].status().code(), static_cast<int>(absl::StatusCode::kInvalidArgument));
  EXPECT_NE(run.results[0].status().message().find("2.???"), std::string::npos)
      << run.results[0].status().message();
  EXPECT_EQ(run.results[1].sequence(), 2u);
}

TEST(ValidUtf8Test, KeepsWellFormedTextAndMarksEveryOtherByte) {
  EXPECT_EQ(ValidUtf8("plain ascii"), "plain ascii");
  EXPECT_EQ(ValidUtf8("\xc2\xb1 \xe2\x80\xa6 \xf0\x9f\x99\x82"),
            "\xc2\xb1 \xe2\x80\xa6 \xf0\x9f\x99\x82");
  EXPECT_EQ(ValidUtf8("\xff\xfe"), "??");
  EXPECT_EQ(ValidUtf8("\xc0\xaf"), "??");            // overlong '/'
  EXPECT_EQ(ValidUtf8("\xed\xa0\x80"), "???");       // a surrogate
  EXPECT_EQ(ValidUtf8("\xf4\x90\x80\x80"), "????");  // past U+10FFFF
  EXPECT_EQ(ValidUtf8("a\xe2\x80"), "a??");          // truncated
  EXPECT_EQ(ValidUtf8(std::string("a\0b", 3)), std::string("a\0b", 3));
}

// Every unary method, the listings too (the API fuzzer found them answering UNIMPLEMENTED with
// no message).
TEST_F(StreamHardeningTest, UndecodableUnaryRequestGetsInvalidArgument) {
  Start(Config());
  grpc::GenericStub generic(channel_);
  for (const std::string method : {"SolvePnP", "ListBackends", "ListModels"}) {
    grpc::CompletionQueue cq;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto call = generic.PrepareUnaryCall(&context, "/neuropose.v1.PoseService/" + method,
                                         BytesOf(std::string(kNotProtobuf, 3)), &cq);
    call->StartCall();
    grpc::ByteBuffer response;
    grpc::Status status;
    call->Finish(&response, &status, nullptr);
    ASSERT_TRUE(Await(cq));
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << method;
    const std::string message = method == "SolvePnP" ? "SolveRequest" : method + "Request";
    EXPECT_NE(status.error_message().find("not a neuropose.v1." + message), std::string::npos)
        << method << ": " << status.error_message();
  }
}

// An open stream that never sends, for the stream-slot tests.
struct IdleStream {
  IdleStream(PoseService::Stub& stub, const std::string& client) {
    context.AddMetadata("x-neuropose-client", client);
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    stream = stub.StreamPoses(&context);
  }
  // Reads until the end; the final status.
  grpc::Status End() {
    v1::PoseResult ignored;
    while (stream->Read(&ignored)) {
    }
    return stream->Finish();
  }
  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReaderWriter<v1::PoseFrame, v1::PoseResult>> stream;
};

TEST_F(StreamHardeningTest, OneClientCannotHoldEveryStreamSlot) {
  DaemonConfig config = Config();
  config.max_streams = 4;
  config.max_streams_per_client = 2;
  Start(config);
  IdleStream a(*stub_, "greedy");
  IdleStream b(*stub_, "greedy");
  // Opened: the first read of each waits, so make sure the daemon registered both first.
  ASSERT_TRUE(HealthAnswers(5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  IdleStream c(*stub_, "greedy");
  const grpc::Status refused = c.End();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("max_streams_per_client"), std::string::npos);
  // Another client is still served.
  const StreamRun other = Stream({Packed(1, {0, 100'000})}, "quiet-robot");
  EXPECT_TRUE(other.status.ok()) << other.status.error_message();
  EXPECT_FALSE(other.results.empty());
  a.context.TryCancel();
  b.context.TryCancel();
  a.End();
  b.End();
}

TEST_F(StreamHardeningTest, IdleStreamsAreEndedToFreeTheirSlot) {
  DaemonConfig config = Config();
  config.stream_idle_timeout_ms = 300;
  config.metrics_listen = "127.0.0.1:0";
  Start(config);
  IdleStream idle(*stub_, "sleepy");
  const grpc::Status status = idle.End();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_NE(status.error_message().find("idle_timeout_ms"), std::string::npos)
      << status.error_message();
  // Reported by budget, never by client.
  const test_support::CommandRun scrape = test_support::RunCommand(
      "curl -sf --max-time 10 http://" + daemon_->metrics_address() + "/metrics");
  EXPECT_NE(scrape.out.find(R"(neuropose_budget_refusals_total{budget="idle_timeout_ms"} 1)"),
            std::string::npos)
      << scrape.out;
  EXPECT_NE(scrape.out.find("neuropose_stack_memory_bytes 0"), std::string::npos);
  EXPECT_EQ(scrape.out.find("sleepy"), std::string::npos);
}

// An event stream's frame buffer is reserved at its worst case (a hostile stream can touch
// every page) against its client's budget and the daemon's: a client that has used up its own
// is refused in band while others are served, the daemon's total caps all clients, and a
// stream's reservation returns when it ends. Reported in the metrics.
TEST_F(StreamHardeningTest, FrameBuffersAreReservedWithinTheClientAndDaemonBudgets) {
  absl::StatusOr<pipeline::PoseModel> model = pipeline::FindPoseModel("testnet", *root_);
  ASSERT_TRUE(model.ok()) << model.status();
  events::StackOptions options;
  options.frames = model->spose.network.frames;
  options.sensor = {model->sensor_width, model->sensor_height};
  const int64_t worst = EventStream::ReservedBytes(options);
  // At least 2·J frames of 2·H·W floats, each cell also listed once (a 32-bit index).
  EXPECT_GE(worst,
            int64_t{2} * options.frames * 2 * options.sensor.width * options.sensor.height * 8);
  EXPECT_EQ(events::EventStacker::MaxMemoryBytes(options),
            int64_t{2} * options.frames * 2 * options.sensor.width * options.sensor.height * 8);
  DaemonConfig config = Config();
  config.metrics_listen = "127.0.0.1:0";
  // Room for one stream per client and two in all.
  config.max_frame_mib_per_client = static_cast<int>((worst >> 20) + 1);
  config.max_frame_mib = static_cast<int>((2 * worst >> 20) + 1);
  ASSERT_LT(int64_t{config.max_frame_mib_per_client} << 20, 2 * worst);
  ASSERT_LT(int64_t{config.max_frame_mib} << 20, 3 * worst);
  Start(config);
  // Opens a stream and sends one chunk that completes no stack: the stream then holds its frame
  // buffer and has nothing to answer.
  const auto open = [&](IdleStream& stream) { return stream.stream->Write(Packed(1, {0, 10})); };
  const auto reserved_reaches = [&](int64_t bytes) {
    for (int i = 0;
         i < 500 * test_support::TimeScale() && daemon_->frame_memory().total_bytes() != bytes;
         ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return daemon_->frame_memory().total_bytes() == bytes;
  };
  IdleStream a(*stub_, "robot-a");
  ASSERT_TRUE(open(a));
  ASSERT_TRUE(reserved_reaches(worst));
  EXPECT_EQ(daemon_->frame_memory().client_bytes("robot-a"), worst);

  // robot-a's second stream does not fit its budget: refused in band, the stream goes on.
  IdleStream a2(*stub_, "robot-a");
  ASSERT_TRUE(open(a2));
  v1::PoseResult refused;
  ASSERT_TRUE(a2.stream->Read(&refused));
  EXPECT_EQ(refused.status().code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.status().message().find("streams.max_frame_mib_per_client"), std::string::npos)
      << refused.status().message();

  // Another client still gets its stream; a third client then passes the daemon's budget.
  IdleStream b(*stub_, "robot-b");
  ASSERT_TRUE(open(b));
  ASSERT_TRUE(reserved_reaches(2 * worst));
  IdleStream c(*stub_, "robot-c");
  ASSERT_TRUE(open(c));
  ASSERT_TRUE(c.stream->Read(&refused));
  EXPECT_EQ(refused.status().code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.status().message().find("streams.max_frame_mib"), std::string::npos)
      << refused.status().message();
  EXPECT_EQ(refused.status().message().find("per_client"), std::string::npos)
      << refused.status().message();

  const test_support::CommandRun scrape = test_support::RunCommand(
      "curl -sf --max-time 10 http://" + daemon_->metrics_address() + "/metrics");
  EXPECT_NE(scrape.out.find(absl::StrCat("neuropose_frame_memory_bytes ", 2 * worst)),
            std::string::npos)
      << scrape.out;
  EXPECT_NE(
      scrape.out.find(R"(neuropose_budget_refusals_total{budget="max_frame_mib_per_client"} 1)"),
      std::string::npos);
  EXPECT_NE(scrape.out.find(R"(neuropose_budget_refusals_total{budget="max_frame_mib"} 1)"),
            std::string::npos);

  // robot-a's stream ends: its reservation returns, and its refused stream can now start.
  a.stream->WritesDone();
  EXPECT_TRUE(a.End().ok());
  ASSERT_TRUE(reserved_reaches(worst));
  ASSERT_TRUE(a2.stream->Write(Packed(2, {100'000, 100'010})));
  ASSERT_TRUE(reserved_reaches(2 * worst));
  for (IdleStream* stream : {&a2, &b, &c}) {
    stream->stream->WritesDone();
    EXPECT_TRUE(stream->End().ok());
  }
  EXPECT_TRUE(reserved_reaches(0));
}

// A TCP connection to `address` (HOST:PORT on loopback) that sends the start of a request and
// then nothing.
int HalfSentRequest(const std::string& address) {
  const size_t colon = address.rfind(':');
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<uint16_t>(std::stoi(address.substr(colon + 1))));
  inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0 || ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof(to)) != 0) return -1;
  const char partial[] = "GET /metrics HTTP/1.1\r\nHost: x\r\n";
  if (::send(fd, partial, sizeof(partial) - 1, 0) < 0) return -1;
  return fd;
}

TEST_F(StreamHardeningTest, HalfSentHttpRequestsDoNotBlockMetrics) {
  DaemonConfig config = Config();
  config.metrics_listen = "127.0.0.1:0";
  Start(config);
  std::vector<int> held;
  for (int i = 0; i < 4; ++i) {
    const int fd = HalfSentRequest(daemon_->metrics_address());
    ASSERT_GE(fd, 0);
    held.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  // Before: two server threads, each held 30 s by a half-sent request.
  const test_support::CommandRun scrape = test_support::RunCommand(
      "curl -sf --max-time 10 http://" + daemon_->metrics_address() + "/metrics");
  EXPECT_NE(scrape.out.find("neuropose_active_streams"), std::string::npos);
  for (const int fd : held) ::close(fd);
}

}  // namespace
}  // namespace neuropose::server

namespace neuropose::server {
namespace {

// A backend that never finishes on its own: it waits for its stop condition (a test double for
// a solve that runs far past its deadline), or one that throws.
class StuckBackend final : public backends::PoseBackend {
 public:
  explicit StuckBackend(bool throws) : throws_(throws) {}
  std::string_view name() const override { return "cpu"; }
  absl::StatusOr<backends::SolveResult> Solve(const geometry::PnPProblem& problem,
                                              uint64_t seed) const override {
    return SolveUntil(problem, seed,
                      neuropnp::StopCondition(absl::Now() + absl::Seconds(60), nullptr));
  }
  absl::StatusOr<backends::SolveResult> SolveUntil(
      const geometry::PnPProblem&, uint64_t, const neuropnp::StopCondition& stop) const override {
    if (throws_) throw std::runtime_error("boom: a bug in the backend");
    for (int done = 0;; ++done) {
      RETURN_IF_ERROR(stop.Check(done, 1'000'000));
      absl::SleepFor(absl::Milliseconds(1));
    }
  }

 private:
  const bool throws_;
};

v1::SolveRequest SceneRequest() {
  const eval::PnPInstance instance = neuropose::test_support::SatelliteInstance(0.2, 1.0, 3, 3.0);
  v1::SolveRequest request;
  *request.mutable_correspondences() = CorrespondencesFromProblem(instance.problem);
  request.mutable_options()->set_backend("cpu");
  return request;
}

class FaultyBackendTest : public ::testing::Test {
 protected:
  void Start(bool throws, int timeout_ms) {
    DaemonConfig config;
    config.listen = "127.0.0.1:0";
    config.metrics_listen = "";
    config.models_dir = ::testing::TempDir() + "/no-models";
    config.default_timeout_ms = timeout_ms;
    config.backends = {{.name = "cpu", .workers = 1, .settings = "halting"}};
    absl::StatusOr<std::unique_ptr<Daemon>> daemon =
        Daemon::Start(config,
                      [throws](std::string_view, const backends::BackendConfig&)
                          -> absl::StatusOr<std::unique_ptr<backends::PoseBackend>> {
                        return std::make_unique<StuckBackend>(throws);
                      });
    ASSERT_TRUE(daemon.ok()) << daemon.status();
    daemon_ = *std::move(daemon);
    stub_ = v1::PoseService::NewStub(
        grpc::CreateChannel(daemon_->address(), grpc::InsecureChannelCredentials()));
  }
  grpc::Status Solve(v1::PoseResult& result, grpc::ClientContext* given = nullptr) {
    grpc::ClientContext own;
    grpc::ClientContext& context = given != nullptr ? *given : own;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    return stub_->SolvePnP(&context, SceneRequest(), &result);
  }
  int CpuBusy() {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::ListBackendsResponse response;
    if (!stub_->ListBackends(&context, {}, &response).ok()) return -1;
    return static_cast<int>(response.backends(0).busy());
  }
  std::unique_ptr<Daemon> daemon_;
  std::unique_ptr<v1::PoseService::Stub> stub_;
};

// The job's deadline (the daemon's default timeout, 400 ms) stops the solve: the caller gets
// DEADLINE_EXCEEDED from the daemon, the worker is free again, and the daemon answered other
// calls meanwhile.
TEST_F(FaultyBackendTest, ASolvePastItsDeadlineIsStoppedAndReleasesItsWorker) {
  Start(/*throws=*/false, 400);
  std::atomic<bool> saw_stuck{false}, solved{false};
  std::thread meanwhile([&] {
    // Answered while the worker is stuck: polled for as long as the solve is out (on a loaded
    // machine the job can start well after the call is sent).
    while (!saw_stuck && !solved) {
      saw_stuck = CpuBusy() == 1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  v1::PoseResult result;
  const grpc::Status status = Solve(result);
  solved = true;
  meanwhile.join();
  EXPECT_TRUE(saw_stuck);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_NE(status.error_message().find("the deadline passed after"), std::string::npos)
      << status.error_message();
  for (int i = 0; i < 100 && CpuBusy() != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(CpuBusy(), 0);
  // The worker takes the next job (and stops it at its deadline too).
  EXPECT_EQ(Solve(result).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
}

TEST_F(FaultyBackendTest, ACancelledCallStopsItsRunningSolve) {
  Start(/*throws=*/false, 60'000);
  grpc::ClientContext context;
  std::thread canceller([&] {
    for (int i = 0; i < 200 && CpuBusy() != 1; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    context.TryCancel();
  });
  v1::PoseResult result;
  EXPECT_EQ(Solve(result, &context).error_code(), grpc::StatusCode::CANCELLED);
  canceller.join();
  int busy = 1;
  for (int i = 0; i < 300 && (busy = CpuBusy()) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(busy, 0) << "the cancelled solve still holds its worker";
}

TEST_F(FaultyBackendTest, ABackendThatThrowsFailsItsJobOnly) {
  Start(/*throws=*/true, 10'000);
  for (int i = 0; i < 2; ++i) {
    v1::PoseResult result;
    const grpc::Status status = Solve(result);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INTERNAL);
    EXPECT_NE(status.error_message().find("boom"), std::string::npos) << status.error_message();
  }
  // The worker is still busy while the answer goes out: wait for it to come back.
  int busy = 1;
  for (int i = 0; i < 300 && (busy = CpuBusy()) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(busy, 0);
}

}  // namespace
}  // namespace neuropose::server
