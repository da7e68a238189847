// What a Client and a PoseStream hold (the public header keeps gRPC out of robots' builds).
#pragma once

#include <atomic>
#include <memory>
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
  // The sending thread's: the last sequence sent, and whether the first event chunk went.
  uint64_t sequence = 0;
  bool events_started = false;
  std::atomic<bool> send_closed{false};
  // The reading thread's.
  bool read_ended = false;
  std::optional<absl::Status> finished;
};

// A gRPC status as an absl::Status with the same code and the daemon's message.
absl::Status FromGrpc(const grpc::Status& status);

}  // namespace neuropose::client
