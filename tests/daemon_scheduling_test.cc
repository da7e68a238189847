// neuroposed end to end, scheduling under load (packing, fairness, bounds, deadlines,
// cancellation): a real daemon on an ephemeral loopback port, real gRPC clients
// (tests/daemon_harness.h).
#include "tests/daemon_harness.h"

namespace neuropose::server {
namespace {

using namespace test_support;

TEST(DaemonSchedulingTest, SmallLoihiJobsQueuedTogetherShareAChip) {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "loihi2", .workers = 1, .settings = ""}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(8, "loihi2");
  // Frames sent back to back queue up behind the first one's solve (~10 ms); the chip then
  // takes the rest together. Tried a few times, as it depends on arrival times.
  uint32_t most_on_chip = 0;
  for (int attempt = 0; attempt < 3 && most_on_chip < 2; ++attempt) {
    grpc::ClientContext context;
    SetDeadline(context, 60000);
    auto stream = stub->StreamPoses(&context);
    for (int i = 0; i < static_cast<int>(frames.size()); ++i) {
      v1::PoseFrame frame;
      frame.set_sequence(i + 1);
      *frame.mutable_request() = frames[i].request;
      ASSERT_TRUE(stream->Write(frame));
    }
    stream->WritesDone();
    v1::PoseResult result;
    double static_share = 0;
    while (stream->Read(&result)) {
      ASSERT_EQ(result.status().code(), 0) << result.status().message();
      const v1::ChipFigures& chip = result.figures().chip();
      most_on_chip = std::max(most_on_chip, chip.jobs_on_chip());
      EXPECT_LE(chip.jobs_on_chip(), chip.problems_per_chip());
      if (chip.jobs_on_chip() > 1) static_share = chip.static_energy_j() / chip.chip_time_s();
      if (chip.jobs_on_chip() == 1) {
        EXPECT_NEAR(result.energy().joules(), chip.dynamic_energy_j() + chip.static_energy_j(),
                    1e-12);
      }
    }
    ASSERT_TRUE(stream->Finish().ok());
    if (most_on_chip > 1) {
      // A packed job pays its share of the chip's static power, not all of it.
      v1::PoseResult alone;
      ASSERT_TRUE(Solve(*stub, frames[0].request, &alone).ok());
      ASSERT_EQ(alone.figures().chip().jobs_on_chip(), 1u);
      const double full =
          alone.figures().chip().static_energy_j() / alone.figures().chip().chip_time_s();
      EXPECT_LT(static_share, full * 0.75);
    }
  }
  EXPECT_GE(most_on_chip, 2u);
}

TEST(DaemonSchedulingTest, ManyConcurrentClientsGetEveryResultOnce) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  const std::vector<Frame> frames = SceneFrames(4, "opencv-epnp");
  constexpr int kClients = 32;
  constexpr int kEach = 6;
  std::vector<std::vector<std::string>> seen(kClients);
  std::atomic<int> failures{0};
  std::vector<std::thread> clients;
  for (int c = 0; c < kClients; ++c) {
    clients.emplace_back([&, c] {
      auto stub = StubFor(*daemon);  // a channel per client, like separate robots
      for (int k = 0; k < kEach; ++k) {
        v1::SolveRequest request = frames[k % frames.size()].request;
        request.set_id(absl::StrCat(c, "/", k));
        request.mutable_options()->set_backend(k % 2 ? "opencv-epnp" : "any");
        v1::PoseResult result;
        const grpc::Status status = Solve(*stub, request, &result, absl::StrCat("robot-", c));
        if (!status.ok()) {
          ++failures;
          continue;
        }
        seen[c].push_back(result.id());
      }
    });
  }
  for (auto& t : clients) t.join();
  EXPECT_EQ(failures.load(), 0);
  for (int c = 0; c < kClients; ++c) {
    ASSERT_EQ(seen[c].size(), static_cast<size_t>(kEach));
    for (int k = 0; k < kEach; ++k) EXPECT_EQ(seen[c][k], absl::StrCat(c, "/", k));
  }
}

TEST(DaemonSchedulingTest, OverloadedQueueRejectsWithoutLosingAnything) {
  DaemonConfig config = SlowCpuConfig();
  config.max_queued = 3;
  config.max_queued_per_client = 3;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  const v1::SolveRequest request = SceneFrames(1, "cpu")[0].request;
  constexpr int kCalls = 12;
  const std::vector<grpc::Status> statuses =
      SolveConcurrently(*daemon, request, kCalls, [](int) { return "same-robot"; });
  int ok = 0;
  int exhausted = 0;
  std::string unexpected;
  for (const grpc::Status& status : statuses) {
    if (status.ok()) {
      ++ok;
    } else if (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++exhausted;
      EXPECT_NE(status.error_message().find("retry later"), std::string::npos);
    } else {
      unexpected += absl::StrCat(status.error_code(), ": ", status.error_message(), "; ");
    }
  }
  EXPECT_EQ(ok + exhausted, kCalls) << unexpected;
  EXPECT_GE(exhausted, 1);
  EXPECT_GE(ok, 3);  // at least the three the queue holds
  // Exactly the accepted calls ran.
  EXPECT_EQ(CompletedJobs(*daemon), ok);
}

TEST(DaemonSchedulingTest, QuietClientWaitStaysBoundedUnderAFlood) {
  DaemonConfig config = SlowCpuConfig();
  config.stream_max_in_flight = 12;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  const std::vector<Frame> frames = SceneFrames(3, "cpu");
  // The flooder keeps about 12 frames queued through one stream.
  auto flood_stub = StubFor(*daemon);
  grpc::ClientContext flood_context;
  SetDeadline(flood_context, 120000);
  flood_context.AddMetadata("x-neuropose-client", "flooder");
  auto flood = flood_stub->StreamPoses(&flood_context);
  std::atomic<bool> stop{false};
  std::thread flood_writer([&] {
    for (uint64_t s = 1; !stop.load(); ++s) {
      v1::PoseFrame frame;
      frame.set_sequence(s);
      *frame.mutable_request() = frames[s % 3].request;
      if (!flood->Write(frame)) break;
    }
    flood->WritesDone();
  });
  // The slowest solve of the flood's, which the quiet client may find in service.
  std::atomic<double> flood_slowest_ms{0};
  std::thread flood_reader([&] {
    v1::PoseResult result;
    while (flood->Read(&result)) {
      flood_slowest_ms.store(std::max(flood_slowest_ms.load(), result.timing().compute_ms()));
    }
  });
  // Let the flood's frames fill the queue.
  for (int i = 0; i < 200 && daemon->queue().queued() < 8; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_GE(daemon->queue().queued(), 8);
  auto quiet_stub = StubFor(*daemon);
  std::vector<double> waits;
  std::vector<double> computes;
  for (int i = 0; i < 4; ++i) {
    v1::PoseResult result;
    ASSERT_TRUE(Solve(*quiet_stub, frames[0].request, &result, "quiet").ok());
    waits.push_back(result.timing().queue_ms());
    computes.push_back(result.timing().compute_ms());
  }
  stop.store(true);
  flood_context.TryCancel();
  flood_writer.join();
  flood_reader.join();
  flood->Finish();
  // Fair share: the quiet client waits for at most the job in service plus one of the
  // flood's, not for the dozen the flood has queued.
  // Under a parallel test run the solves' times vary, so the bound is in the slowest solve seen.
  const double slowest_compute =
      std::max(flood_slowest_ms.load(), *std::max_element(computes.begin(), computes.end()));
  for (double wait : waits)
    EXPECT_LE(wait, 2.5 * slowest_compute + 20) << "slowest solve " << slowest_compute << " ms";
}

TEST(DaemonSchedulingTest, StreamReadsOnlyWhatItHasRoomFor) {
  DaemonConfig config = SlowCpuConfig();
  config.stream_max_in_flight = 2;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(12, "cpu");
  grpc::ClientContext context;
  SetDeadline(context, 60000);
  auto stream = stub->StreamPoses(&context);
  std::thread writer([&] {
    for (int i = 0; i < static_cast<int>(frames.size()); ++i) {
      v1::PoseFrame frame;
      frame.set_sequence(i + 1);
      *frame.mutable_request() = frames[i].request;
      if (!stream->Write(frame)) break;
    }
    stream->WritesDone();
  });
  // However fast the client writes, the daemon holds at most the window of this stream.
  int most = 0;
  for (int i = 0; i < 40; ++i) {
    // One snapshot (the frames name cpu, so the pool's own count holds them): reading the
    // queue and the pools apart could count a job that starts in between twice. Jobs running,
    // not workers busy: a worker is still busy while its job's answer goes out and the
    // stream's next frame is read, which once made this count 3 (a job counted twice).
    int held = 0;
    for (const auto& pool : daemon->queue().Pools()) held += pool.queued + pool.running;
    most = std::max(most, held);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::vector<uint64_t> sequences;
  v1::PoseResult result;
  while (stream->Read(&result)) sequences.push_back(result.sequence());
  writer.join();
  ASSERT_TRUE(stream->Finish().ok());
  EXPECT_LE(most, 2);
  EXPECT_GE(most, 1);
  ASSERT_EQ(sequences.size(), frames.size());
  for (size_t i = 0; i < sequences.size(); ++i) EXPECT_EQ(sequences[i], i + 1);
}

TEST(DaemonSchedulingTest, DeadlinesAreHonoredAndExpiredJobsNeverRunOrAreStopped) {
  DaemonConfig config = SlowCpuConfig();
  const v1::SolveRequest request = SceneFrames(1, "cpu")[0].request;
  // One solve's time on this machine as it is now (sanitizers, load): solves past their
  // deadline are stopped, so the timeout must let the first ones finish.
  double solve_ms = 0;
  {
    auto probe = StartDaemon(config);
    ASSERT_NE(probe, nullptr);
    v1::PoseResult result;
    ASSERT_TRUE(Solve(*StubFor(*probe), request, &result).ok());
    solve_ms = result.timing().compute_ms();
  }
  // About two and a half solves: the first calls run, the next is stopped at the deadline,
  // those that must wait longer expire unstarted.
  config.default_timeout_ms = std::max(50, static_cast<int>(2.5 * solve_ms));
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  constexpr int kCalls = 8;
  const std::vector<grpc::Status> statuses =
      SolveConcurrently(*daemon, request, kCalls, [](int i) { return "r" + std::to_string(i); });
  int ok = 0;
  int expired = 0;
  int stopped = 0;  // started, then stopped at the deadline (their workers were released)
  for (const grpc::Status& status : statuses) {
    ok += status.ok();
    if (status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) {
      ++expired;
      const bool not_started = status.error_message().find("not started") != std::string::npos;
      const bool stopped_late =
          status.error_message().find("the deadline passed after") != std::string::npos;
      stopped += stopped_late;
      EXPECT_TRUE(not_started || stopped_late) << status.error_message();
    }
  }
  EXPECT_GE(ok, 1);
  EXPECT_GE(expired, 2);
  EXPECT_EQ(ok + expired, kCalls);
  EXPECT_EQ(CompletedJobs(*daemon), ok + stopped);
}

TEST(DaemonSchedulingTest, CancellingAStreamWithdrawsItsQueuedFrames) {
  DaemonConfig config = SlowCpuConfig();
  config.stream_max_in_flight = 10;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(10, "cpu");
  grpc::ClientContext context;
  SetDeadline(context, 60000);
  auto stream = stub->StreamPoses(&context);
  for (int i = 0; i < 10; ++i) {
    v1::PoseFrame frame;
    frame.set_sequence(i + 1);
    *frame.mutable_request() = frames[i].request;
    ASSERT_TRUE(stream->Write(frame));
  }
  v1::PoseResult first;
  ASSERT_TRUE(stream->Read(&first));
  context.TryCancel();
  v1::PoseResult ignored;
  while (stream->Read(&ignored)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  for (int i = 0; i < 200 && daemon->queue().queued() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(daemon->queue().queued(), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_LE(CompletedJobs(*daemon),
            3);  // the first, the one running at the cancel, perhaps one more
  // Another client is unaffected.
  v1::PoseResult result;
  EXPECT_TRUE(Solve(*stub, frames[0].request, &result).ok());
}

#ifdef NEUROPOSE_CLI
TEST(DaemonSchedulingTest, ClientKilledMidStreamLosesOnlyItsOwnWork) {
  DaemonConfig config = SlowCpuConfig();
  config.stream_max_in_flight = 16;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  // The real CLI streams 40 frames; it is killed after its first answer.
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    dup2(out[1], STDOUT_FILENO);
    close(out[0]);
    execl(NEUROPOSE_CLI, NEUROPOSE_CLI, "stream", "--server", daemon->address().c_str(),
          "--backend", "cpu", "--demo_frames", "40", static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  char c = 0;
  while (read(out[0], &c, 1) == 1 && c != '\n') {
  }
  EXPECT_EQ(c, '\n') << "the CLI printed no result";
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  close(out[0]);
  for (int i = 0; i < 300 && daemon->queue().queued() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(daemon->queue().queued(), 0) << "the dead client's frames are still queued";
  auto stub = StubFor(*daemon);
  v1::PoseResult result;
  EXPECT_TRUE(Solve(*stub, SceneFrames(1, "cpu")[0].request, &result).ok());
}
#endif

}  // namespace
}  // namespace neuropose::server
