// What a Client and a PoseStream hold (the public header keeps gRPC out of robots' builds).
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>

#include <grpcpp/grpcpp.h>

#include "grpc/health/v1/health.grpc.pb.h"
#include "neuropose/client.h"
#include "neuropose/v1/pose_service.grpc.pb.h"

namespace neuropose::client {

struct Client::State {
  ConnectOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::PoseService::Stub> poses;
  std::unique_ptr<grpc::health::v1::Health::Stub> health;

  // A context with the deadline, token and client name of every call.
  void Prepare(grpc::ClientContext& context) const;
};

struct PoseStream::State {
  StreamOptions options;
  grpc::ClientContext context;  // outlives `call`
  std::unique_ptr<grpc::ClientReaderWriter<v1::PoseFrame, v1::PoseResult>> call;
  // gRPC's sync stream takes one write and one read at a time, and Finish with neither
  // outstanding: send_mu serializes the send side (Write, WritesDone), read_mu the read side
  // (Read), and Finish takes both, so that it is safe from either thread.
  std::mutex send_mu;
  uint64_t sequence = 0;        // the last sequence sent (send_mu)
  bool events_started = false;  // whether the first event chunk went (send_mu)
  std::atomic<bool> send_closed{false};
  std::mutex read_mu;
  bool read_ended = false;               // (read_mu)
  std::optional<absl::Status> finished;  // (read_mu and send_mu)
};

// A gRPC status as an absl::Status with the same code and the daemon's message.
absl::Status FromGrpc(const grpc::Status& status);

}  // namespace neuropose::client
