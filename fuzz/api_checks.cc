#include "fuzz/api_checks.h"

#include <cmath>
#include <optional>

#include <Eigen/Dense>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "fuzz/fuzz_checks.h"
#include "neuropose/v1/pose_service.pb.h"
#include "server/event_stream.h"

namespace neuropose::fuzz {
namespace {

ApiCoverage coverage;

// What the server says of a frame it could not parse (pose_service.cc); no other answer says it.
constexpr char kUndecodableFrame[] = "is not a neuropose.v1.PoseFrame";

// The call and what came back: enough to tell which frame an answer belongs to.
std::string Describe(const ApiCall& call, const CallRecord& record) {
  std::string out = absl::StrCat(
      MethodName(call.method), " call with ", call.messages.size(), " message(s) (deadline ",
      call.deadline_ms, " ms, cancel after ", call.cancel_after, ", half-close ", call.half_close,
      "): status ", record.status.error_code(), " \"", record.status.error_message(), "\", ",
      record.answers.size(), " answer(s), ", record.frames_written, " frame(s) written");
  if (call.method != ApiMethod::kStreamPoses) return out;
  absl::StrAppend(&out, "\n  frames:");
  for (const std::string& bytes : call.messages) {
    v1::PoseFrame frame;
    if (!frame.ParseFromString(bytes)) {
      absl::StrAppend(&out, " [undecodable]");
    } else {
      absl::StrAppend(&out, " [", frame.sequence(), frame.has_request() ? " request" : "",
                      frame.has_events() ? " events" : "", "]");
    }
  }
  absl::StrAppend(&out, "\n  answers:");
  for (const std::string& bytes : record.answers) {
    v1::PoseResult result;
    if (!result.ParseFromString(bytes)) {
      absl::StrAppend(&out, " [not a PoseResult: \"", absl::CHexEscape(bytes.substr(0, 160)),
                      "\"]");
    } else {
      absl::StrAppend(&out, " [", result.sequence(), " code ", result.status().code(),
                      result.has_stack() ? absl::StrCat(" stack ", result.stack().index()) : "",
                      " \"", result.status().message().substr(0, 100), "\"]");
    }
  }
  return out;
}

// Codes that would be our bugs: the fuzzed daemon never drains and serves every backend.
bool IsBugCode(int code) {
  switch (static_cast<grpc::StatusCode>(code)) {
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::INTERNAL:
    case grpc::StatusCode::DATA_LOSS:
    case grpc::StatusCode::UNIMPLEMENTED:
    case grpc::StatusCode::UNAVAILABLE:
      return true;
    default:
      return code < 0 || code > 16;
  }
}

void CheckStatus(int code, const std::string& message, const ApiCall& call,
                 const std::string& what) {
  NEUROPOSE_FUZZ_CHECK(!IsBugCode(code), what);
  if (code != 0) NEUROPOSE_FUZZ_CHECK(!message.empty(), absl::StrCat(what, ": no message"));
  if (code == static_cast<int>(grpc::StatusCode::DEADLINE_EXCEEDED)) {
    NEUROPOSE_FUZZ_CHECK(call.deadline_ms > 0, absl::StrCat(what, ": deadline without one set"));
  }
  NEUROPOSE_FUZZ_CHECK(code != static_cast<int>(grpc::StatusCode::CANCELLED),
                       absl::StrCat(what, ": a cancelled answer was delivered"));
}

// An answer as a PoseResult, with the checks every answer passes. `points` bounds the inliers.
v1::PoseResult CheckResult(const std::string& bytes, const ApiCall& call, int points,
                           const std::string& what) {
  v1::PoseResult result;
  NEUROPOSE_FUZZ_CHECK(result.ParseFromString(bytes), absl::StrCat(what, ": not a PoseResult"));
  const std::string about = absl::StrCat(what, ": answer status ", result.status().code(), " \"",
                                         result.status().message(), "\"");
  CheckStatus(result.status().code(), result.status().message(), call, about);
  ++coverage.answers;
  if (result.has_stack()) ++coverage.stacks;
  if (result.status().code() != 0) {
    ++coverage.refused;
    return result;
  }
  ++coverage.poses;
  const v1::Pose& pose = result.pose();
  NEUROPOSE_FUZZ_CHECK(pose.rotation_size() == 9 && pose.translation_size() == 3,
                       absl::StrCat(about, ": OK without a pose"));
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = pose.rotation(i);
  const Eigen::Vector3d t(pose.translation(0), pose.translation(1), pose.translation(2));
  NEUROPOSE_FUZZ_CHECK(R.allFinite() && t.allFinite(), absl::StrCat(about, ": pose not finite"));
  const double orthonormal = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  NEUROPOSE_FUZZ_CHECK(orthonormal < 1e-6 && R.determinant() > 0,
                       absl::StrCat(about, ": R is not a rotation (|R'R - I| = ", orthonormal,
                                    ", det ", R.determinant(), ")"));
  int64_t previous = -1;
  for (uint32_t inlier : result.inliers()) {
    NEUROPOSE_FUZZ_CHECK(static_cast<int64_t>(inlier) > previous && inlier < uint32_t(points),
                         absl::StrCat(about, ": inliers [", absl::StrJoin(result.inliers(), ","),
                                      "] of ", points, " points"));
    previous = inlier;
  }
  return result;
}

// A message over the daemon's max_message_bytes (its default, 4 MiB).
bool Oversized(const ApiCall& call) {
  for (const std::string& m : call.messages) {
    if (m.size() > (size_t{4} << 20)) return true;
  }
  return false;
}

int CorrespondenceCount(const v1::SolveRequest& request) {
  return request.correspondences().points2d_size() / 2;
}

void CheckUnary(const ApiCall& call, const CallRecord& record, const std::string& what) {
  if (record.status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED && Oversized(call)) return;
  CheckStatus(record.status.error_code(), record.status.error_message(), call, what);
  if (call.method == ApiMethod::kSolvePnP) {
    v1::SolveRequest request;
    const bool parses = request.ParseFromString(call.messages.front());
    if (!parses && record.status.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED) {
      NEUROPOSE_FUZZ_CHECK(record.status.error_code() == grpc::StatusCode::INVALID_ARGUMENT,
                           absl::StrCat(what, ": undecodable request not INVALID_ARGUMENT"));
    }
    if (record.status.ok()) {
      NEUROPOSE_FUZZ_CHECK(record.answers.size() == 1, what);
      CheckResult(record.answers.front(), call, CorrespondenceCount(request), what);
    }
    return;
  }
  const bool parses = call.method == ApiMethod::kListBackends
                          ? v1::ListBackendsRequest().ParseFromString(call.messages.front())
                          : v1::ListModelsRequest().ParseFromString(call.messages.front());
  if (!parses && record.status.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED) {
    NEUROPOSE_FUZZ_CHECK(record.status.error_code() == grpc::StatusCode::INVALID_ARGUMENT,
                         absl::StrCat(what, ": undecodable request not INVALID_ARGUMENT"));
  }
  if (record.status.ok()) {
    NEUROPOSE_FUZZ_CHECK(record.answers.size() == 1, what);
    if (call.method == ApiMethod::kListBackends) {
      v1::ListBackendsResponse response;
      NEUROPOSE_FUZZ_CHECK(response.ParseFromString(record.answers.front()), what);
    } else {
      v1::ListModelsResponse response;
      NEUROPOSE_FUZZ_CHECK(response.ParseFromString(record.answers.front()), what);
    }
  }
}

void CheckStream(const ApiCall& call, const CallRecord& record, const ServiceUnderFuzz& service,
                 const std::string& what) {
  const grpc::StatusCode final_code = record.status.error_code();
  if (!record.status.ok()) {
    NEUROPOSE_FUZZ_CHECK(!record.status.error_message().empty(),
                         absl::StrCat(what, ": a final status without a message"));
  }
  if (final_code == grpc::StatusCode::RESOURCE_EXHAUSTED && Oversized(call)) {
    // gRPC refuses a message over max_message_bytes and ends the call: what the client asked for.
  } else if (record.cancelled_by_client) {
    NEUROPOSE_FUZZ_CHECK(final_code == grpc::StatusCode::CANCELLED ||
                             final_code == grpc::StatusCode::DEADLINE_EXCEEDED ||
                             final_code == grpc::StatusCode::OK,
                         what);
  } else if (!record.status.ok()) {
    NEUROPOSE_FUZZ_CHECK(final_code == grpc::StatusCode::DEADLINE_EXCEEDED && call.deadline_ms > 0,
                         what);
  }
  // Calls run one at a time and the daemon is idle between them, so all the stack memory is
  // this stream's.
  NEUROPOSE_FUZZ_CHECK(
      record.max_stack_bytes <= int64_t{ServiceUnderFuzz::kStreamBudgetMib} << 20,
      absl::StrCat(what, ": stack memory ", record.max_stack_bytes, " B over the stream budget"));
  NEUROPOSE_FUZZ_CHECK(
      record.max_frame_bytes <= int64_t{ServiceUnderFuzz::kFrameTotalBudgetMib} << 20,
      absl::StrCat(what, ": frame memory ", record.max_frame_bytes, " B over the daemon's budget"));

  // Walk the frames in order, taking each one's answers.
  size_t next = 0;
  int64_t last_stack_index = -1;
  int f = 0;
  for (; f < record.frames_written && next < record.answers.size(); ++f) {
    const std::string at = absl::StrCat(what, "; frame ", f, ", answer ", next);
    v1::PoseFrame frame;
    v1::PoseResult first;
    NEUROPOSE_FUZZ_CHECK(first.ParseFromString(record.answers[next]),
                         absl::StrCat(at, ": not a PoseResult"));
    if (!frame.ParseFromString(call.messages[static_cast<size_t>(f)])) {
      NEUROPOSE_FUZZ_CHECK(
          first.status().code() == static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT) &&
              first.status().message().find(kUndecodableFrame) != std::string::npos,
          absl::StrCat(at, ": undecodable frame answered with ", first.status().code(), " \"",
                       first.status().message(), "\""));
      ++next;
      continue;
    }
    if (!frame.has_events() || frame.has_request()) {
      const v1::PoseResult result =
          CheckResult(record.answers[next], call, CorrespondenceCount(frame.request()), at);
      NEUROPOSE_FUZZ_CHECK(result.sequence() == frame.sequence() && !result.has_stack(),
                           absl::StrCat(at, ": answer for sequence ", result.sequence(),
                                        " where the frame has ", frame.sequence()));
      if (frame.has_events()) {
        NEUROPOSE_FUZZ_CHECK(
            result.status().code() == static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT),
            absl::StrCat(at, ": a frame with both inputs was not refused"));
      }
      ++next;
      continue;
    }
    // An event chunk: maybe one error without a stack, then its stacks; none is possible.
    int taken = 0;
    int with_events = 0;
    while (next < record.answers.size()) {
      v1::PoseResult result;
      NEUROPOSE_FUZZ_CHECK(result.ParseFromString(record.answers[next]), at);
      if (result.sequence() != frame.sequence() ||
          result.status().message().find(kUndecodableFrame) != std::string::npos) {
        break;
      }
      if (!result.has_stack()) {
        if (taken > 0) break;  // an error comes first; this one is the next frame's
      }
      result = CheckResult(record.answers[next], call, service.model_landmarks(), at);
      if (result.has_stack()) {
        NEUROPOSE_FUZZ_CHECK(
            static_cast<int64_t>(result.stack().index()) > last_stack_index &&
                result.stack().start_t_us() < result.stack().end_t_us(),
            absl::StrCat(at, ": stack ", result.stack().index(), " (", result.stack().start_t_us(),
                         "..", result.stack().end_t_us(), " us) after stack ", last_stack_index));
        last_stack_index = static_cast<int64_t>(result.stack().index());
        if (result.stack().events() > 0) ++with_events;
      }
      ++taken;
      ++next;
    }
    // At most kMaxStacksPerChunk stacks with events; runs of quiet stacks between them are
    // bounded only by the chunk's events (a dropped stack with events still splits them).
    NEUROPOSE_FUZZ_CHECK(with_events <= server::EventStream::kMaxStacksPerChunk,
                         absl::StrCat(at, ": ", with_events, " stacks with events for one chunk"));
  }
  NEUROPOSE_FUZZ_CHECK(next == record.answers.size(),
                       absl::StrCat(what, ": answer ", next, " matches no frame"));
  if (record.status.ok() && !record.cancelled_by_client) {
    // Every frame was written and answered; only an event chunk may have no answer (it
    // completed no stack).
    NEUROPOSE_FUZZ_CHECK(record.frames_written == static_cast<int>(call.messages.size()),
                         absl::StrCat(what, ": OK before every frame was written"));
    for (; f < record.frames_written; ++f) {
      v1::PoseFrame frame;
      const bool chunk = frame.ParseFromString(call.messages[static_cast<size_t>(f)]) &&
                         frame.has_events() && !frame.has_request();
      NEUROPOSE_FUZZ_CHECK(
          chunk, absl::StrCat(what, ": frame ", f, " has no answer though the stream ended OK"));
    }
  }
}

}  // namespace

const ApiCoverage& Coverage() { return coverage; }

void CheckCall(const ApiCall& call, const CallRecord& record, const ServiceUnderFuzz& service) {
  const std::string what = Describe(call, record);
  ++coverage.calls;
  if (call.method == ApiMethod::kStreamPoses) coverage.frames += record.frames_written;
  if (!record.status.ok()) ++coverage.refused;
  if (record.cancelled_by_client) ++coverage.cancelled;
  if (call.method == ApiMethod::kStreamPoses) {
    CheckStream(call, record, service, what);
  } else {
    CheckUnary(call, record, what);
  }
}

}  // namespace neuropose::fuzz
