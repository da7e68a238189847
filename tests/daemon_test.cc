// neuroposed end to end: a real daemon on an ephemeral loopback port, real gRPC clients.
#include "server/daemon.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include "backends/registry.h"
#include "client/demo_frames.h"
#include "eval/instances.h"
#include "geometry/metrics.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "io/text_file.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "proto/correspondences.h"
#include "server/proto_convert.h"
#include "tests/run_command.h"
#include "tests/time_scale.h"

namespace neuropose::server {
namespace {

using v1::PoseService;

// Sanitizer builds run many times slower: tools/setup.sh sanitize stretches every deadline
// of these tests by NEUROPOSE_TEST_TIME_SCALE.
int Scaled(int ms) { return ms * test_support::TimeScale(); }

// Loopback only. Metrics are off except where tested: the exposer takes ~2 s to stop.
DaemonConfig TestConfig() {
  DaemonConfig config;
  config.listen = "127.0.0.1:0";
  config.metrics_listen = "";
  config.drain_deadline_ms = Scaled(10000);
  config.default_timeout_ms = Scaled(30000);
  return config;
}

// One cpu worker at the paper's settings (about 70 ms per solve at N = 25 on the reference
// machine): slow enough for queues to form.
DaemonConfig SlowCpuConfig() {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "cpu", .workers = 1, .settings = "paper", .serves_any = true}};
  return config;
}

std::unique_ptr<Daemon> StartDaemon(const DaemonConfig& config) {
  absl::StatusOr<std::unique_ptr<Daemon>> daemon = Daemon::Start(config);
  EXPECT_TRUE(daemon.ok()) << daemon.status();
  return daemon.ok() ? *std::move(daemon) : nullptr;
}

std::unique_ptr<PoseService::Stub> StubFor(const Daemon& daemon) {
  return PoseService::NewStub(
      grpc::CreateChannel(daemon.address(), grpc::InsecureChannelCredentials()));
}

void SetDeadline(grpc::ClientContext& context, int ms = 30000) {
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(Scaled(ms)));
}

struct Frame {
  v1::SolveRequest request;
  geometry::Pose truth;
};

// Frames of the built-in satellite scene (N = 18, 30% outliers) with their true poses.
std::vector<Frame> SceneFrames(int count, const std::string& backend, uint64_t seed = 7) {
  const eval::ObjectScene scene = eval::BuiltinScene("fresh-satellite", count, seed);
  std::mt19937_64 rng(seed);
  const eval::NoiseSetting setting{"test", 1.0, 10.0, 50.0, 3.0};
  std::vector<Frame> frames;
  for (int i = 0; i < count; ++i) {
    const eval::PnPInstance instance = eval::PerturbInstance(
        scene.camera, scene.landmarks, scene.keypoints[i], scene.poses[i], setting, 0.3, rng);
    Frame frame;
    frame.truth = instance.truth;
    v1::SolveRequest& request = frame.request;
    request.set_id("frame-" + std::to_string(i));
    request.mutable_options()->set_backend(backend);
    request.mutable_options()->set_seed(1);
    *request.mutable_correspondences() = CorrespondencesFromProblem(instance.problem);
    frames.push_back(std::move(frame));
  }
  return frames;
}

geometry::Pose PoseOf(const v1::PoseResult& result) {
  geometry::Pose pose;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) pose.R(r, c) = result.pose().rotation(3 * r + c);
  }
  for (int i = 0; i < 3; ++i) pose.t(i) = result.pose().translation(i);
  return pose;
}

// The service adds nothing to a solve: the backend that ran it, in process, with the same seed,
// gives the same pose and inliers (daemon cpu pools run the "halting" settings by default).
void ExpectSameAsInProcess(const v1::SolveRequest& request, const v1::PoseResult& result) {
  backends::BackendConfig in_process;
  if (result.backend() == "cpu") in_process.neuropnp.halt_on_convergence = true;
  auto local = *backends::MakeBackend(result.backend(), in_process);
  const auto problem = *ProblemFromRequest(request, InputLimits{});
  const auto expected = *local->Solve(problem, request.options().seed());
  const geometry::Pose pose = PoseOf(result);
  EXPECT_LT((expected.pose.R - pose.R).norm(), 1e-12) << result.backend();
  EXPECT_LT((expected.pose.t - pose.t).norm(), 1e-9) << result.backend();
  ASSERT_EQ(result.inliers_size(), static_cast<int>(expected.inliers.size()));
  for (int i = 0; i < result.inliers_size(); ++i) {
    EXPECT_EQ(static_cast<int>(result.inliers(i)), expected.inliers[i]);
  }
}

grpc::Status Solve(PoseService::Stub& stub, const v1::SolveRequest& request, v1::PoseResult* result,
                   const std::string& client = "", int deadline_ms = 30000) {
  grpc::ClientContext context;
  SetDeadline(context, deadline_ms);  // scaled there
  if (!client.empty()) context.AddMetadata("x-neuropose-client", client);
  return stub.SolvePnP(&context, request, result);
}

TEST(DaemonTest, UnaryRoundTripOnEachBackend) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(1, "");
  for (const std::string backend : {"cpu", "loihi2", "opencv-epnp", "any", ""}) {
    v1::SolveRequest request = frames[0].request;
    request.mutable_options()->set_backend(backend);
    v1::PoseResult result;
    const grpc::Status status = Solve(*stub, request, &result);
    ASSERT_TRUE(status.ok()) << backend << ": " << status.error_message();
    EXPECT_EQ(result.id(), "frame-0");
    EXPECT_EQ(result.status().code(), 0);
    if (backend == "cpu" || backend == "loihi2" || backend == "opencv-epnp") {
      EXPECT_EQ(result.backend(), backend);
    }
    const geometry::Pose pose = PoseOf(result);
    EXPECT_LT(geometry::RotationErrorDeg(pose.R, frames[0].truth.R), 15.0) << backend;
    ExpectSameAsInProcess(request, result);
    const Eigen::Quaterniond q(result.pose().quaternion().w(), result.pose().quaternion().x(),
                               result.pose().quaternion().y(), result.pose().quaternion().z());
    EXPECT_LT((q.toRotationMatrix() - pose.R).norm(), 1e-9);
    EXPECT_GE(result.inliers_size(), 6);
    EXPECT_GT(result.timing().compute_ms(), 0);
    EXPECT_GE(result.timing().total_ms(), result.timing().compute_ms());
    EXPECT_EQ(result.energy().source(), "modeled");
    EXPECT_GT(result.energy().joules(), 0);
    if (result.backend() == "loihi2") {
      EXPECT_GT(result.figures().chip().time_steps(), 0u);
      EXPECT_GT(result.figures().chip().cores(), 0u);
      EXPECT_GT(result.figures().chip().problems_per_chip(), 0u);
      EXPECT_GE(result.figures().chip().jobs_on_chip(), 1u);
      EXPECT_NE(result.energy().detail().find("profile"), std::string::npos);
    }
    if (result.backend() == "cpu") {
      EXPECT_GT(result.figures().network().neurons(), 0u);
      EXPECT_GT(result.figures().network().gradient_steps(), 0u);
    }
  }
}

TEST(DaemonTest, ListBackendsHealthAndReflection) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto channel = grpc::CreateChannel(daemon->address(), grpc::InsecureChannelCredentials());
  auto stub = PoseService::NewStub(channel);
  {
    grpc::ClientContext context;
    SetDeadline(context);
    v1::ListBackendsResponse response;
    ASSERT_TRUE(stub->ListBackends(&context, {}, &response).ok());
    std::set<std::string> names;
    for (const auto& info : response.backends()) {
      names.insert(info.name());
      EXPECT_EQ(info.state(), v1::BackendInfo::SERVING);
      EXPECT_GE(info.capacity(), 1u);
    }
    EXPECT_EQ(names, (std::set<std::string>{"cpu", "loihi2", "opencv-epnp"}));
  }
  auto health = grpc::health::v1::Health::NewStub(channel);
  for (const std::string service : {"", "neuropose.v1.PoseService"}) {
    grpc::ClientContext context;
    SetDeadline(context);
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    ASSERT_TRUE(health->Check(&context, request, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  // Server reflection (v1alpha in gRPC 1.51), asked on the wire: ServerReflectionRequest
  // {list_services: ""} is field 7, length 0.
  grpc::GenericStub generic(channel);
  grpc::ClientContext context;
  SetDeadline(context);
  grpc::CompletionQueue cq;
  auto call = generic.PrepareCall(
      &context, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag = nullptr;
  bool ok = false;
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  const char request_bytes[] = {0x3a, 0x00};
  grpc::Slice slice(request_bytes, sizeof request_bytes);
  grpc::ByteBuffer request(&slice, 1);
  call->Write(request, reinterpret_cast<void*>(2));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  grpc::ByteBuffer response;
  call->Read(&response, reinterpret_cast<void*>(3));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_NE(bytes.find("neuropose.v1.PoseService"), std::string::npos);
  EXPECT_NE(bytes.find("grpc.health.v1.Health"), std::string::npos);
  context.TryCancel();
  grpc::Status finish_status;
  call->Finish(&finish_status, reinterpret_cast<void*>(4));
  while (cq.Next(&tag, &ok)) {
    if (tag == reinterpret_cast<void*>(4)) break;
  }
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
}

TEST(DaemonTest, BadRequestsGetInvalidArgumentNamingTheField) {
  DaemonConfig config = TestConfig();
  config.max_points = 100;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const v1::SolveRequest good = SceneFrames(1, "opencv-epnp")[0].request;
  struct Case {
    std::string name;
    std::function<void(v1::SolveRequest&)> spoil;
    std::string expected;
    grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT;
  };
  const std::vector<Case> cases = {
      {"no input", [](auto& r) { r.clear_correspondences(); }, "no input"},
      {"K size",
       [](auto& r) { r.mutable_correspondences()->mutable_camera()->mutable_k()->RemoveLast(); },
       "camera.k"},
      {"odd 2D", [](auto& r) { r.mutable_correspondences()->add_points2d(1); }, "points2d"},
      {"mismatch",
       [](auto& r) {
         auto* c = r.mutable_correspondences();
         c->add_points2d(1);
         c->add_points2d(2);
       },
       "points3d"},
      {"nan", [](auto& r) { r.mutable_correspondences()->set_points3d(0, std::nan("")); },
       "finite"},
      {"threshold", [](auto& r) { r.mutable_correspondences()->set_threshold_px(-1); },
       "threshold_px"},
      {"too many",
       [](auto& r) {
         auto* c = r.mutable_correspondences();
         for (int i = 0; i < 100; ++i) {
           c->add_points2d(i);
           c->add_points2d(i);
           c->add_points3d(i);
           c->add_points3d(i * 0.5);
           c->add_points3d(1 + i);
         }
       },
       "limit of 100"},
      {"backend", [](auto& r) { r.mutable_options()->set_backend("gpu"); }, "unknown backend"},
      {"priority", [](auto& r) { r.mutable_options()->set_priority(9); }, "priority"},
      {"id", [](auto& r) { r.set_id(std::string(300, 'x')); }, "id"},
      {"too few",
       [](auto& r) {
         auto* c = r.mutable_correspondences();
         c->mutable_points2d()->Truncate(8);
         c->mutable_points3d()->Truncate(12);
       },
       "correspondences"},
  };
  for (const Case& c : cases) {
    v1::SolveRequest request = good;
    c.spoil(request);
    v1::PoseResult result;
    const grpc::Status status = Solve(*stub, request, &result);
    EXPECT_EQ(status.error_code(), c.code) << c.name << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(c.expected), std::string::npos)
        << c.name << ": " << status.error_message();
  }
  // The daemon is unharmed.
  v1::PoseResult result;
  EXPECT_TRUE(Solve(*stub, good, &result).ok());
}

TEST(DaemonTest, OversizedMessageIsRejected) {
  DaemonConfig config = TestConfig();
  config.max_message_bytes = 4096;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  v1::SolveRequest request = SceneFrames(1, "opencv-epnp")[0].request;
  request.set_id("big");
  for (int i = 0; i < 1000; ++i) request.mutable_correspondences()->add_points2d(i);
  v1::PoseResult result;
  EXPECT_EQ(Solve(*stub, request, &result).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

TEST(DaemonTest, StreamAnswersInOrderWithInBandErrors) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  std::vector<Frame> frames = SceneFrames(24, "any");
  grpc::ClientContext context;
  SetDeadline(context, 60000);
  auto stream = stub->StreamPoses(&context);
  std::thread writer([&] {
    uint64_t sequence = 100;
    for (int i = 0; i < static_cast<int>(frames.size()); ++i) {
      v1::PoseFrame frame;
      frame.set_sequence(i == 12 ? 50 : ++sequence);  // frame 12 goes backwards
      *frame.mutable_request() = frames[i].request;
      if (i == 7) frame.mutable_request()->mutable_correspondences()->add_points2d(0);
      if (i == 9) frame.mutable_request()->mutable_options()->set_backend("nope");
      ASSERT_TRUE(stream->Write(frame));
    }
    stream->WritesDone();
  });
  std::vector<v1::PoseResult> results;
  v1::PoseResult result;
  while (stream->Read(&result)) results.push_back(result);
  writer.join();
  ASSERT_TRUE(stream->Finish().ok());
  ASSERT_EQ(results.size(), frames.size());
  for (int i = 0; i < static_cast<int>(results.size()); ++i) {
    EXPECT_EQ(results[i].id(), "frame-" + std::to_string(i));
    if (i == 7 || i == 9 || i == 12) {
      EXPECT_EQ(results[i].status().code(), grpc::StatusCode::INVALID_ARGUMENT) << i;
      EXPECT_FALSE(results[i].status().message().empty());
    } else {
      EXPECT_EQ(results[i].status().code(), 0) << i << results[i].status().message();
      ExpectSameAsInProcess(frames[i].request, results[i]);
    }
  }
  EXPECT_EQ(results[0].sequence(), 101u);
  EXPECT_EQ(results[12].sequence(), 50u);
}

TEST(DaemonTest, SmallLoihiJobsQueuedTogetherShareAChip) {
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

TEST(DaemonTest, ManyConcurrentClientsGetEveryResultOnce) {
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

// `calls` SolvePnP calls at once, each from its own channel as `client_of(i)`; their statuses.
std::vector<grpc::Status> SolveConcurrently(const Daemon& daemon, const v1::SolveRequest& request,
                                            int calls,
                                            const std::function<std::string(int)>& client_of) {
  std::vector<grpc::Status> statuses(calls);
  std::vector<std::thread> threads;
  for (int i = 0; i < calls; ++i) {
    threads.emplace_back([&, i] {
      auto stub = StubFor(daemon);
      v1::PoseResult result;
      statuses[i] = Solve(*stub, request, &result, client_of(i));
    });
  }
  for (auto& t : threads) t.join();
  return statuses;
}

// Jobs the daemon's workers ran, over all pools.
int64_t CompletedJobs(Daemon& daemon) {
  int64_t completed = 0;
  for (const auto& pool : daemon.queue().Pools()) completed += pool.completed;
  return completed;
}

TEST(DaemonTest, OverloadedQueueRejectsWithoutLosingAnything) {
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

TEST(DaemonTest, QuietClientWaitStaysBoundedUnderAFlood) {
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

TEST(DaemonTest, StreamReadsOnlyWhatItHasRoomFor) {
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

TEST(DaemonTest, DeadlinesAreHonoredAndExpiredJobsNeverRunOrAreStopped) {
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

TEST(DaemonTest, CancellingAStreamWithdrawsItsQueuedFrames) {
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
TEST(DaemonTest, ClientKilledMidStreamLosesOnlyItsOwnWork) {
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

TEST(DaemonTest, TokensMapToClientsAndPriorities) {
  DaemonConfig config = TestConfig();
  config.tokens = {
      {.token = "robot-a-secret-0123456789",
       .client = "robot-a",
       .priorities = {2, 3},
       .weight = 1},
      {.token = "operator-secret-0123456789", .client = "operator", .priorities = {}, .weight = 2}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  v1::SolveRequest request = SceneFrames(1, "opencv-epnp")[0].request;
  auto call = [&](const std::string& authorization, int priority) {
    grpc::ClientContext context;
    SetDeadline(context);
    if (!authorization.empty()) context.AddMetadata("authorization", authorization);
    v1::SolveRequest r = request;
    r.mutable_options()->set_priority(priority);
    v1::PoseResult result;
    return stub->SolvePnP(&context, r, &result);
  };
  EXPECT_EQ(call("", 0).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(call("Bearer wrong-token-000000000000", 0).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(call("Basic robot-a-secret-0123456789", 0).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(call("Bearer robot-a-secret-0123456789", 0).ok());  // default level 2
  EXPECT_TRUE(call("Bearer robot-a-secret-0123456789", 3).ok());
  const grpc::Status denied = call("Bearer robot-a-secret-0123456789", 1);
  EXPECT_EQ(denied.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(denied.error_message().find("robot-a"), std::string::npos);
  EXPECT_TRUE(call("Bearer operator-secret-0123456789", 1).ok());
  {
    grpc::ClientContext context;
    SetDeadline(context);
    v1::ListBackendsResponse response;
    EXPECT_EQ(stub->ListBackends(&context, {}, &response).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    SetDeadline(context);
    auto stream = stub->StreamPoses(&context);
    v1::PoseResult result;
    EXPECT_FALSE(stream->Read(&result));
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
}

// Runs a shell command; true when it exits 0.
bool Run(const std::string& command) { return std::system(command.c_str()) == 0; }

// A CA, a server certificate for 127.0.0.1 and a client certificate, made by openssl.
class Certificates {
 public:
  Certificates() {
    dir_ = std::filesystem::temp_directory_path() / ("neuropose-tls-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    const std::string d = dir_.string();
    const std::string quiet = " >/dev/null 2>&1";
    ok_ = Run("cd " + d +
              " && openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=test-ca"
              " -keyout ca.key -out ca.pem" +
              quiet) &&
          Run("cd " + d + " && printf 'subjectAltName=IP:127.0.0.1,DNS:localhost' > san.ext") &&
          Run("cd " + d +
              " && openssl req -newkey rsa:2048 -nodes -subj /CN=127.0.0.1"
              " -keyout server.key -out server.csr" +
              quiet) &&
          Run("cd " + d +
              " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key"
              " -CAcreateserial -days 2 -extfile san.ext -out server.pem" +
              quiet) &&
          Run("cd " + d +
              " && openssl req -newkey rsa:2048 -nodes -subj /CN=robot"
              " -keyout client.key -out client.csr" +
              quiet) &&
          Run("cd " + d +
              " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key"
              " -CAcreateserial -days 2 -out client.pem" +
              quiet);
  }
  ~Certificates() { std::filesystem::remove_all(dir_); }
  bool ok() const { return ok_; }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string text(const std::string& name) const {
    return io::ReadTextFile((dir_ / name).string()).value_or("");
  }

 private:
  std::filesystem::path dir_;
  bool ok_ = false;
};

grpc::Status SolveOver(const std::shared_ptr<grpc::ChannelCredentials>& credentials,
                       const Daemon& daemon) {
  auto stub = PoseService::NewStub(grpc::CreateChannel(daemon.address(), credentials));
  v1::PoseResult result;
  return Solve(*stub, SceneFrames(1, "opencv-epnp")[0].request, &result, "", 5000);
}

TEST(DaemonTest, TlsAndMutualTls) {
  Certificates certs;
  ASSERT_TRUE(certs.ok()) << "openssl could not make test certificates";
  DaemonConfig config = TestConfig();
  config.tls_cert_file = certs.path("server.pem");
  config.tls_key_file = certs.path("server.key");
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = certs.text("ca.pem");
  {
    auto daemon = StartDaemon(config);
    ASSERT_NE(daemon, nullptr);
    EXPECT_TRUE(SolveOver(grpc::SslCredentials(trusting), *daemon).ok());
    EXPECT_FALSE(SolveOver(grpc::InsecureChannelCredentials(), *daemon).ok());
  }
  config.tls_client_ca_file = certs.path("ca.pem");
  config.require_client_cert = true;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  EXPECT_FALSE(SolveOver(grpc::SslCredentials(trusting), *daemon).ok());
  grpc::SslCredentialsOptions with_cert = trusting;
  with_cert.pem_cert_chain = certs.text("client.pem");
  with_cert.pem_private_key = certs.text("client.key");
  EXPECT_TRUE(SolveOver(grpc::SslCredentials(with_cert), *daemon).ok());
  DaemonConfig missing = config;
  missing.tls_key_file = certs.path("absent.key");
  EXPECT_EQ(Daemon::Start(missing).status().code(), absl::StatusCode::kNotFound);
}

// Whether a TCP connection to HOST:PORT (IPv4) is accepted.
bool AcceptsConnections(const std::string& address) {
  const size_t colon = address.rfind(':');
  sockaddr_in peer{};
  peer.sin_family = AF_INET;
  peer.sin_port = htons(static_cast<uint16_t>(std::stoi(address.substr(colon + 1))));
  inet_pton(AF_INET, address.substr(0, colon).c_str(), &peer.sin_addr);
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  const bool connected = connect(fd, reinterpret_cast<sockaddr*>(&peer), sizeof(peer)) == 0;
  close(fd);
  return connected;
}

grpc::health::v1::HealthCheckResponse::ServingStatus HealthAt(const std::string& address,
                                                              const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(
      grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  SetDeadline(context, 2000);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  if (!stub->Check(&context, request, &response).ok()) {
    return grpc::health::v1::HealthCheckResponse::UNKNOWN;
  }
  return response.status();
}

// The kubelet's grpc probe speaks plaintext only: a TLS daemon offers health on a second port.
TEST(DaemonTest, PlaintextHealthEndpointBesideTls) {
  Certificates certs;
  ASSERT_TRUE(certs.ok()) << "openssl could not make test certificates";
  DaemonConfig config = SlowCpuConfig();
  config.tls_cert_file = certs.path("server.pem");
  config.tls_key_file = certs.path("server.key");
  config.health_listen = "127.0.0.1:0";
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  ASSERT_FALSE(daemon->health_address().empty());
  using Health = grpc::health::v1::HealthCheckResponse;
  EXPECT_EQ(HealthAt(daemon->health_address(), ""), Health::SERVING);
  EXPECT_EQ(HealthAt(daemon->health_address(), "neuropose.v1.PoseService"), Health::SERVING);
  // Only health there: the pose service is not reachable without TLS.
  auto channel = grpc::CreateChannel(daemon->health_address(), grpc::InsecureChannelCredentials());
  v1::PoseResult result;
  const std::vector<Frame> frames = SceneFrames(1, "cpu");
  EXPECT_EQ(Solve(*PoseService::NewStub(channel), frames[0].request, &result, "x").error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
  // A job keeps the drain busy; meanwhile the probe sees NOT_SERVING, not a closed port.
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = certs.text("ca.pem");
  std::thread busy([&] {
    auto stub = PoseService::NewStub(
        grpc::CreateChannel(daemon->address(), grpc::SslCredentials(trusting)));
    v1::PoseResult busy_result;
    EXPECT_TRUE(Solve(*stub, frames[0].request, &busy_result, "busy").ok());
  });
  for (int i = 0; i < 200 && daemon->queue().Pools()[0].busy == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::thread shutdown([&] { daemon->Shutdown(); });
  bool saw_not_serving = false;
  for (int i = 0; i < 200 && !saw_not_serving; ++i) {
    saw_not_serving = HealthAt(daemon->health_address(), "") == Health::NOT_SERVING;
  }
  EXPECT_TRUE(saw_not_serving);
  busy.join();
  shutdown.join();
  EXPECT_NE(HealthAt(daemon->health_address(), ""), Health::SERVING);
}

TEST(DaemonTest, GracefulShutdownFinishesAcceptedWork) {
  auto daemon = StartDaemon(SlowCpuConfig());
  ASSERT_NE(daemon, nullptr);
  const std::vector<Frame> frames = SceneFrames(1, "cpu");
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
  // An open, idle stream: it must be ended by the daemon, not left hanging.
  auto stream_stub = StubFor(*daemon);
  grpc::ClientContext stream_context;
  SetDeadline(stream_context, 60000);
  auto stream = stream_stub->StreamPoses(&stream_context);
  for (int i = 0; i < 200 && daemon->queue().queued() < kCalls - 1; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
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
  for (int i = 0; i < kCalls; ++i) EXPECT_TRUE(statuses[i].ok()) << statuses[i].error_message();
  v1::PoseResult ignored;
  EXPECT_FALSE(stream->Read(&ignored));
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAVAILABLE);
  shutdown.join();
}

TEST(DaemonTest, BadConfigurationsAreRefused) {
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
  absl::StatusOr<DaemonConfig> good = ParseDaemonConfig(
      R"({"backends": [{"name": "cpu", "workers": 3, "settings": "fast"}],
          "queue": {"max_queued": 10, "max_queued_per_client": 5}})");
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_EQ(good->backends.size(), 1u);
  EXPECT_EQ(good->backends[0].workers, 3);
  EXPECT_EQ(good->max_queued, 10);
  DaemonConfig taken = TestConfig();
  auto first = StartDaemon(taken);
  ASSERT_NE(first, nullptr);
  taken.listen = first->address();
  EXPECT_EQ(Daemon::Start(taken).status().code(), absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace neuropose::server

namespace neuropose::server {
namespace {

std::string HttpGet(const std::string& url) {
  return neuropose::test_support::RunCommand("curl -sf --max-time 5 " + url).out;
}

TEST(DaemonMetricsTest, CountsRequestsByBackendAndStatusWithoutClientIds) {
  DaemonConfig config = TestConfig();
  config.metrics_listen = "127.0.0.1:0";
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  ASSERT_FALSE(daemon->metrics_address().empty());
  auto stub = StubFor(*daemon);
  v1::SolveRequest request = SceneFrames(1, "opencv-epnp")[0].request;
  for (int i = 0; i < 3; ++i) {
    v1::PoseResult result;
    ASSERT_TRUE(Solve(*stub, request, &result, "robot-secret-name").ok());
  }
  request.mutable_correspondences()->add_points2d(1);
  v1::PoseResult result;
  EXPECT_FALSE(Solve(*stub, request, &result, "robot-secret-name").ok());
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext context;
    v1::ListBackendsResponse backends;
    ASSERT_TRUE(stub->ListBackends(&context, {}, &backends).ok());
  }
  grpc::ClientContext models_context;
  v1::ListModelsResponse models;
  ASSERT_TRUE(stub->ListModels(&models_context, {}, &models).ok());
  const std::string text = HttpGet("http://" + daemon->metrics_address() + "/metrics");
  ASSERT_FALSE(text.empty()) << "no answer from " << daemon->metrics_address();
  EXPECT_NE(
      text.find(R"(neuropose_requests_total{backend="opencv-epnp",code="OK",rpc="SolvePnP"} 3)"),
      std::string::npos)
      << text;
  EXPECT_NE(
      text.find(
          R"(neuropose_requests_total{backend="none",code="INVALID_ARGUMENT",rpc="SolvePnP"} 1)"),
      std::string::npos);
  // Listings are unary calls too.
  EXPECT_NE(text.find(R"(neuropose_requests_total{backend="none",code="OK",rpc="ListBackends"} 2)"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find(R"(neuropose_requests_total{backend="none",code="OK",rpc="ListModels"} 1)"),
            std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_compute_seconds_count{backend="opencv-epnp"} 3)"),
            std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_energy_joules_total{backend="opencv-epnp",source="modeled"})"),
            std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_backend_capacity{backend="cpu"} 2)"), std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_queue_depth{backend="any"} 0)"), std::string::npos);
  EXPECT_NE(text.find("neuropose_active_streams 0"), std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_inlier_ratio_count{backend="opencv-epnp"} 3)"),
            std::string::npos);
  EXPECT_EQ(text.find("robot-secret-name"), std::string::npos) << "a client id became a label";
}

}  // namespace
}  // namespace neuropose::server
