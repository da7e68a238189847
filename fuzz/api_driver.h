// The daemon the API fuzzer drives, in this process: neuroposed's own Daemon with every backend
// (NeuroPnP cut to a few hypotheses and iterations so that a solve costs milliseconds, not the
// paper's seconds), a small random-weight SPose model, and tight stack-memory budgets, reached
// through an in-process channel. Calls go through gRPC's generic stub as bytes, so that the
// fuzzer can send what no typed stub would.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include "fuzz/api_script.h"
#include "server/daemon.h"

namespace neuropose::fuzz {

// What one call got back.
struct CallRecord {
  grpc::Status status;
  std::vector<std::string> answers;  // wire bytes of each message received, in order
  int frames_written = 0;            // StreamPoses: frames whose write completed
  bool cancelled_by_client = false;  // the script cancelled the call (TryCancel)
  int64_t max_stack_bytes = 0;       // the daemon's stack memory, sampled at each answer
  int64_t max_frame_bytes = 0;       // and its frame reservations
};

class ServiceUnderFuzz {
 public:
  // Stack-memory budgets of the fuzzed daemon (the config takes MiB).
  static constexpr int kStreamBudgetMib = 1;
  static constexpr int kClientBudgetMib = 2;
  // Frame budgets: room for two streams of the fuzzed model per client (64 x 48: 1.03 MiB
  // reserved each, EventStream::ReservedBytes) and five in all; a stream whose end the daemon
  // has not yet processed may still hold its share when the next call starts.
  static constexpr int kFrameClientBudgetMib = 3;
  static constexpr int kFrameTotalBudgetMib = 6;
  static constexpr int kStreamWindow = 4;
  // A call that takes longer than this is a hang.
  static constexpr int kHangSeconds = 60;

  // Started on first use, once per process (libFuzzer calls the target many times).
  static ServiceUnderFuzz& Get();

  // Runs the call to its end. A call still open after kHangSeconds aborts (a hang).
  CallRecord Run(const ApiCall& call);

  // Waits until the daemon holds nothing from earlier calls: no open stream, no queued or
  // running job, no stack bytes; false if that takes longer than `seconds`.
  bool WaitUntilIdle(double seconds);

  const server::Daemon& daemon() const { return *daemon_; }
  int model_landmarks() const { return model_landmarks_; }

 private:
  ServiceUnderFuzz();

  std::string models_root_;
  std::unique_ptr<server::Daemon> daemon_;
  std::unique_ptr<grpc::GenericStub> stub_;
  int model_landmarks_ = 0;
};

}  // namespace neuropose::fuzz
