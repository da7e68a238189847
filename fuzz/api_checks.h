// What the API fuzzer checks of each call's answers (a broken invariant aborts with the call
// and the answer, via NEUROPOSE_FUZZ_CHECK):
//   - every frame of a stream is answered in order: one answer for a solve request, for a frame
//     that is not a PoseFrame or that carries both inputs; for an event chunk, at most one
//     error, then one answer per stack with events it completed (at most kMaxStacksPerChunk) and
//     per run of quiet stacks between them, each with the frame's sequence; nothing is answered
//     twice and nothing out of turn;
//   - a stream ends OK only when the client half-closed and every frame was answered; otherwise
//     with CANCELLED when the client cancelled and DEADLINE_EXCEEDED when its deadline passed,
//     never with another code;
//   - every non-OK status, in band or not, says why (a message), and is never INTERNAL,
//     UNKNOWN, DATA_LOSS or UNIMPLEMENTED (those would be our bugs);
//   - bytes that are not the method's message get INVALID_ARGUMENT;
//   - an OK pose is a rotation (orthonormal, det +1) with a finite translation, its inliers
//     sorted, distinct and indices of the input; stack answers come in stack order;
//   - the daemon's stack memory stays within the stream's budget (calls run one at a time);
//   - a message over max_message_bytes may end its call with RESOURCE_EXHAUSTED.
#pragma once

#include "fuzz/api_driver.h"
#include "fuzz/api_script.h"

namespace neuropose::fuzz {

void CheckCall(const ApiCall& call, const CallRecord& record, const ServiceUnderFuzz& service);

// What the checked calls reached, summed over the process (for the replay's report: a corpus
// that never gets a pose or a stack checks little).
struct ApiCoverage {
  int64_t calls = 0;
  int64_t frames = 0;
  int64_t answers = 0;
  int64_t poses = 0;      // answers with status OK
  int64_t stacks = 0;     // answers about an event stack
  int64_t refused = 0;    // answers or calls with a non-OK status
  int64_t cancelled = 0;  // calls the script cancelled
};
const ApiCoverage& Coverage();

}  // namespace neuropose::fuzz
