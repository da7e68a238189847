// What the API fuzzer sends: a fuzz input read as a script of calls to neuropose.v1.PoseService
// (unary solves, streams of frames, the two listings), each message already in wire bytes. The
// reading is structure-aware: most choices build well-formed messages from real problems and
// real RAW encodings and then break one thing (a NaN, a huge count, a sequence that goes back,
// a header split in two, a chunk that jumps 2^62 us), and some messages are raw fuzz bytes.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace neuropose::fuzz {

// The model the fuzzed daemon serves, and its sensor: small, so that SPose on a stack costs
// little next to the service paths the fuzzer is after.
inline constexpr char kFuzzModel[] = "testnet";
inline constexpr int kFuzzSensorWidth = 64;
inline constexpr int kFuzzSensorHeight = 48;

enum class ApiMethod { kSolvePnP, kStreamPoses, kListBackends, kListModels };

struct ApiCall {
  ApiMethod method = ApiMethod::kSolvePnP;
  // Wire bytes of each message sent: one for a unary call, the frames of a stream in order.
  std::vector<std::string> messages;
  std::string client;      // x-neuropose-client; "" sends none
  int deadline_ms = 0;     // the call's deadline; 0: none
  int cancel_after = -1;   // StreamPoses: cancel once this many frames are written; -1: never
  bool half_close = true;  // StreamPoses: WritesDone after the last frame (else cancel there)
};

// Any byte string reads as a script of 1 to 3 calls.
std::vector<ApiCall> ApiScriptFromBytes(std::span<const uint8_t> data);

const char* MethodName(ApiMethod method);

}  // namespace neuropose::fuzz
