// neuroposed end to end, its life cycle (graceful shutdown, refused configurations): a real daemon
// on an ephemeral loopback port, real gRPC clients (tests/daemon_harness.h).
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include <sys/un.h>

#include "absl/time/clock.h"
#include "tests/daemon_harness.h"
#include "tests/temp_path.h"

namespace neuropose::server {
namespace {

using namespace test_support;

TEST(DaemonLifecycleTest, GracefulShutdownFinishesAcceptedWork) {
  auto daemon = StartDaemon(SlowCpuConfig());
  ASSERT_NE(daemon, nullptr);
  const std::vector<Frame> frames = SceneFrames(1, "cpu");
  // An open, idle stream: it must be ended by the daemon, not left hanging. One answered frame
  // shows that the daemon holds it: a stream gRPC has not yet handed to the service when the
  // drain starts is failed CANCELLED by gRPC itself (grpc/grpc#41785), not by the daemon.
  auto stream_stub = StubFor(*daemon);
  grpc::ClientContext stream_context;
  SetDeadline(stream_context, 60000);
  auto stream = stream_stub->StreamPoses(&stream_context);
  {
    v1::PoseFrame frame;
    *frame.mutable_request() = frames[0].request;
    ASSERT_TRUE(stream->Write(frame));
    v1::PoseResult answer;
    ASSERT_TRUE(stream->Read(&answer));
    ASSERT_EQ(answer.status().code(), 0) << answer.status().message();
  }
  constexpr int kCalls = 4;
  std::vector<grpc::Status> statuses(kCalls);
  std::vector<std::thread> calls;
  for (int i = 0; i < kCalls; ++i) {
    calls.emplace_back([&, i] {
      auto stub = StubFor(*daemon);
      v1::PoseResult result;
      statuses[i] = Solve(*stub, frames[0].request, &result, "r" + std::to_string(i));
    });
  }
  // Every call must have reached the daemon before the drain starts (one running, the rest
  // queued): on a loaded machine the client threads can take seconds to get there, and a call
  // that arrives after the listener closed is rightly refused, which is not what this tests.
  for (int i = 0; i < 2000 * test_support::TimeScale() && daemon->queue().queued() < kCalls - 1;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_GE(daemon->queue().queued(), kCalls - 1) << "the calls did not reach the daemon";
  auto channel = grpc::CreateChannel(daemon->address(), grpc::InsecureChannelCredentials());
  auto health = grpc::health::v1::Health::NewStub(channel);
  ASSERT_TRUE(
      channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(5)));
  std::thread shutdown([&] { EXPECT_EQ(daemon->Shutdown(), 0); });
  // While draining: the listener is closed (a balancer moves on) and nobody is told SERVING;
  // new work is turned away with UNAVAILABLE, on a new connection or the old one.
  bool stopped_serving = false;
  for (int i = 0; i < 100 && !stopped_serving; ++i) {
    grpc::ClientContext context;
    SetDeadline(context, 1000);
    grpc::health::v1::HealthCheckResponse response;
    const grpc::Status status = health->Check(&context, {}, &response);
    stopped_serving =
        !status.ok() || response.status() == grpc::health::v1::HealthCheckResponse::NOT_SERVING;
    if (!stopped_serving) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_TRUE(stopped_serving);
  // The listener closes at once: a new connection is refused.
  bool refused = false;
  for (int i = 0; i < 400 && !refused; ++i) {
    refused = !AcceptsConnections(daemon->address());
    if (!refused) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_TRUE(refused);
  for (const auto& late_channel :
       {channel, grpc::CreateChannel(daemon->address(), grpc::InsecureChannelCredentials())}) {
    v1::PoseResult late;
    const grpc::Status late_status =
        Solve(*PoseService::NewStub(late_channel), frames[0].request, &late, "late", 2000);
    // UNAVAILABLE (refused, or GOAWAY); a call that reached the transport in the instant before
    // gRPC stopped matching calls is failed CANCELLED by gRPC itself (grpc/grpc#41785), which
    // is why the CLI retries both.
    EXPECT_TRUE(late_status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                late_status.error_code() == grpc::StatusCode::CANCELLED)
        << late_status.error_code() << " " << late_status.error_message();
  }
  for (auto& t : calls) t.join();
  for (int i = 0; i < kCalls; ++i) {
    EXPECT_TRUE(statuses[i].ok()) << "call " << i << ": " << statuses[i].error_code() << " "
                                  << statuses[i].error_message();
  }
  v1::PoseResult ignored;
  EXPECT_FALSE(stream->Read(&ignored));
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAVAILABLE);
  shutdown.join();
}

TEST(DaemonLifecycleTest, BadConfigurationsAreRefused) {
  EXPECT_EQ(ParseDaemonConfig("{").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseDaemonConfig(R"({"listen": 5})").status().code(),
            absl::StatusCode::kInvalidArgument);
  const absl::Status unknown = ParseDaemonConfig(R"({"queue": {"size": 5}})").status();
  EXPECT_NE(unknown.message().find("queue.size"), std::string::npos) << unknown;
  EXPECT_FALSE(ParseDaemonConfig(R"({"backends": [{"name": "gpu"}]})").ok());
  EXPECT_FALSE(ParseDaemonConfig(R"({"backends": [{"name": "cpu", "workers": 0}]})").ok());
  EXPECT_FALSE(
      ParseDaemonConfig(R"({"auth": {"tokens": [{"token": "short", "client": "a"}]}})").ok());
  EXPECT_FALSE(ParseDaemonConfig(R"({"tls": {"cert_file": "a.pem"}})").ok());
  const absl::Status negative = ParseDaemonConfig(R"({"queue": {"inline_max_ms": -1}})").status();
  EXPECT_NE(negative.message().find("queue.inline_max_ms"), std::string::npos) << negative;
  absl::StatusOr<DaemonConfig> good = ParseDaemonConfig(
      R"({"backends": [{"name": "cpu", "workers": 3, "settings": "fast"}],
          "queue": {"max_queued": 10, "max_queued_per_client": 5, "inline_max_ms": 0}})");
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_EQ(good->backends.size(), 1u);
  EXPECT_EQ(good->backends[0].workers, 3);
  EXPECT_EQ(good->max_queued, 10);
  EXPECT_EQ(good->inline_max_ms, 0);
  EXPECT_EQ(ParseDaemonConfig("{}")->inline_max_ms, 2) << "the default";
  absl::StatusOr<DaemonConfig> frames =
      ParseDaemonConfig(R"({"streams": {"max_frame_mib_per_client": 100, "max_frame_mib": 300}})");
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(frames->max_frame_mib_per_client, 100);
  EXPECT_EQ(frames->max_frame_mib, 300);
  const absl::Status no_frames = ParseDaemonConfig(R"({"streams": {"max_frame_mib": 0}})").status();
  EXPECT_NE(no_frames.message().find("streams.max_frame_mib"), std::string::npos) << no_frames;
  EXPECT_EQ(ParseDaemonConfig("{}")->memory_release_interval_ms, 10000) << "the default";
  EXPECT_EQ(ParseDaemonConfig(R"({"memory_release_interval_ms": 0})")->memory_release_interval_ms,
            0);
  const absl::Status no_release =
      ParseDaemonConfig(R"({"memory_release_interval_ms": -5})").status();
  EXPECT_NE(no_release.message().find("memory_release_interval_ms"), std::string::npos)
      << no_release;
  DaemonConfig taken = TestConfig();
  auto first = StartDaemon(taken);
  ASSERT_NE(first, nullptr);
  taken.listen = first->address();
  EXPECT_EQ(Daemon::Start(taken).status().code(), absl::StatusCode::kUnavailable);
}

// This process's threads by name (/proc/self/task/*/comm).
std::map<std::string, int> ThreadNames() {
  std::map<std::string, int> names;
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream comm(task.path() / "comm");
    std::string name;
    if (std::getline(comm, name)) ++names[name];
  }
  return names;
}

// The daemon gives its allocator's free memory back at the configured interval, and runs no
// thread for it when the config turns it off.
TEST(DaemonLifecycleTest, ReleasesFreeMemoryAtTheConfiguredInterval) {
  DaemonConfig config = TestConfig();
  config.memory_release_interval_ms = 20;
  {
    auto daemon = StartDaemon(config);
    ASSERT_NE(daemon, nullptr);
    const absl::Time give_up = absl::Now() + absl::Milliseconds(Scaled(20000));
    while (daemon->memory_release_runs() < 2 && absl::Now() < give_up) {
      absl::SleepFor(absl::Milliseconds(10));
    }
    EXPECT_GE(daemon->memory_release_runs(), 2);
  }
  config.memory_release_interval_ms = 0;
  auto off = StartDaemon(config);
  ASSERT_NE(off, nullptr);
  EXPECT_EQ(ThreadNames()["np-mem-release"], 0) << "a release thread although the config is 0";
}

// The daemon's own threads carry names (base/thread_name.h), so that an operator's `top -H` and
// the soak tell them from gRPC's.
TEST(DaemonLifecycleTest, NamesItsThreads) {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "cpu", .workers = 2, .settings = "v2"}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  std::map<std::string, int> names;
  const absl::Time give_up = absl::Now() + absl::Milliseconds(Scaled(10000));
  while (absl::Now() < give_up) {  // the threads name themselves once they run
    names = ThreadNames();
    if (names["np-w-cpu"] >= 2 && names["np-deadlines"] >= 1 && names["np-feed"] >= 1 &&
        names["np-reaper"] >= 1 && names["np-mem-release"] >= 1) {
      break;
    }
    absl::SleepFor(absl::Milliseconds(10));
  }
  EXPECT_GE(names["np-w-cpu"], 2) << "the pool's workers";
  EXPECT_GE(names["np-deadlines"], 1);
  EXPECT_GE(names["np-feed"], 1);
  EXPECT_GE(names["np-reaper"], 1);
  EXPECT_GE(names["np-mem-release"], 1);
}

// A robot on the daemon's own machine may use a Unix socket: the daemon serves there, refuses a
// path that a running server holds (as a TCP port), takes over a dead server's socket file, and
// removes its own when it shuts down.
TEST(DaemonLifecycleTest, ServesOnAUnixSocket) {
  const std::string path = ProcessTempPath("neuroposed.sock");
  std::filesystem::remove(path);
  {
    // A dead server's socket: bound, closed, left on disk.
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    ASSERT_LT(path.size(), sizeof(address.sun_path));
    std::memcpy(address.sun_path, path.data(), path.size());
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)), 0);
    ::close(fd);
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  DaemonConfig config = TestConfig();
  config.listen = "unix:" + path;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  EXPECT_EQ(daemon->address(), config.listen);
  auto stub = StubFor(*daemon);
  v1::PoseResult result;
  const Frame frame = SceneFrames(1, "opencv-epnp")[0];
  ASSERT_TRUE(Solve(*stub, frame.request, &result).ok());
  ExpectSameAsInProcess(frame.request, result);

  const absl::Status taken = Daemon::Start(config).status();
  EXPECT_EQ(taken.code(), absl::StatusCode::kUnavailable) << taken;
  EXPECT_NE(taken.message().find("running server"), std::string::npos) << taken;
  ASSERT_TRUE(Solve(*stub, frame.request, &result).ok()) << "the first daemon lost its socket";
  daemon->Shutdown();
  EXPECT_FALSE(std::filesystem::exists(path)) << "the socket file outlived the daemon";
}

}  // namespace
}  // namespace neuropose::server
