// What the daemon's end-to-end tests share: a real daemon on an ephemeral loopback port,
// real gRPC clients, frames with known poses, and deadlines stretched for sanitizer builds.
#pragma once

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
#include "cli/demo_frames.h"
#include "eval/instances.h"
#include "geometry/metrics.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "io/text_file.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "proto/correspondences.h"
#include "server/daemon.h"
#include "server/proto_convert.h"
#include "tests/run_command.h"
#include "tests/time_scale.h"

namespace neuropose::test_support {

using server::Daemon;
using server::DaemonConfig;
using v1::PoseService;

// Sanitizer builds run many times slower: tools/setup.sh sanitize stretches every deadline
// of these tests by NEUROPOSE_TEST_TIME_SCALE.
inline int Scaled(int ms) { return ms * TimeScale(); }

// Loopback only. Metrics are off except where tested: the exposer takes ~2 s to stop.
inline DaemonConfig TestConfig() {
  DaemonConfig config;
  config.listen = "127.0.0.1:0";
  config.metrics_listen = "";
  config.drain_deadline_ms = Scaled(10000);
  config.default_timeout_ms = Scaled(30000);
  return config;
}

// One cpu worker at the paper's settings (about 70 ms per solve at N = 25 on the reference
// machine): slow enough for queues to form.
inline DaemonConfig SlowCpuConfig() {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "cpu", .workers = 1, .settings = "paper", .serves_any = true}};
  return config;
}

inline std::unique_ptr<Daemon> StartDaemon(const DaemonConfig& config) {
  absl::StatusOr<std::unique_ptr<Daemon>> daemon = Daemon::Start(config);
  EXPECT_TRUE(daemon.ok()) << daemon.status();
  return daemon.ok() ? *std::move(daemon) : nullptr;
}

inline std::unique_ptr<PoseService::Stub> StubFor(const Daemon& daemon) {
  return PoseService::NewStub(
      grpc::CreateChannel(daemon.address(), grpc::InsecureChannelCredentials()));
}

inline void SetDeadline(grpc::ClientContext& context, int ms = 30000) {
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(Scaled(ms)));
}

struct Frame {
  v1::SolveRequest request;
  geometry::Pose truth;
};

// Frames of the built-in satellite scene (N = 18, 30% outliers) with their true poses.
inline std::vector<Frame> SceneFrames(int count, const std::string& backend, uint64_t seed = 7) {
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

inline geometry::Pose PoseOf(const v1::PoseResult& result) {
  geometry::Pose pose;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) pose.R(r, c) = result.pose().rotation(3 * r + c);
  }
  for (int i = 0; i < 3; ++i) pose.t(i) = result.pose().translation(i);
  return pose;
}

// The service adds nothing to a solve: the backend that ran it, in process, with the same seed,
// gives the same pose and inliers (default cpu and loihi2 pools run v2; a request naming
// "paper" gets the paper's network, with halting on cpu; options.network, server/daemon.cc).
inline void ExpectSameAsInProcess(const v1::SolveRequest& request, const v1::PoseResult& result) {
  backends::BackendConfig in_process;
  if (result.backend() == "cpu") {
    if (request.options().network() == "paper") {
      in_process.neuropnp.halt_on_convergence = true;
    } else {
      in_process.neuropnp = neuropnp::V2Options();
    }
  }
  if (result.backend() == "loihi2" && request.options().network() != "paper") {
    in_process.loihi2 = backends::loihi2::Loihi2V2Options();
  }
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

inline grpc::Status Solve(PoseService::Stub& stub, const v1::SolveRequest& request,
                          v1::PoseResult* result, const std::string& client = "",
                          int deadline_ms = 30000) {
  grpc::ClientContext context;
  SetDeadline(context, deadline_ms);  // scaled there
  if (!client.empty()) context.AddMetadata("x-neuropose-client", client);
  return stub.SolvePnP(&context, request, result);
}

// `calls` SolvePnP calls at once, each from its own channel as `client_of(i)`; their statuses.
inline std::vector<grpc::Status> SolveConcurrently(
    const Daemon& daemon, const v1::SolveRequest& request, int calls,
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
inline int64_t CompletedJobs(Daemon& daemon) {
  int64_t completed = 0;
  for (const auto& pool : daemon.queue().Pools()) completed += pool.completed;
  return completed;
}

// Whether a TCP connection to HOST:PORT (IPv4) is accepted.
inline bool AcceptsConnections(const std::string& address) {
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

inline std::string HttpGet(const std::string& url) {
  return neuropose::test_support::RunCommand("curl -sf --max-time 5 " + url).out;
}

}  // namespace neuropose::test_support
