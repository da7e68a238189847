#include <algorithm>
#include <climits>

#include "client/call_state.h"
#include "proto/request_checks.h"

namespace neuropose::client {
namespace {

// Events per chunk: about 0.4 MB packed, well inside the daemon's default 4 MiB message limit.
constexpr size_t kEventsPerChunk = 32'768;

absl::Status Closed() {
  return absl::FailedPreconditionError(
      "stream: closed or broken; Finish() gives the daemon's status");
}

}  // namespace

PoseStream::PoseStream(std::unique_ptr<State> state) : state_(std::move(state)) {}

PoseStream::~PoseStream() {
  state_->context.TryCancel();  // a no-op once finished
  Finish().IgnoreError();
}

absl::StatusOr<uint64_t> PoseStream::Send(const Problem& problem) {
  v1::PoseFrame frame;
  *frame.mutable_request() = ToRequest(problem, state_->options.solve);
  if (problem.t_us) frame.set_t_us(*problem.t_us);
  return Send(std::move(frame));
}

absl::StatusOr<uint64_t> PoseStream::Send(v1::PoseFrame frame) {
  if (frame.has_request()) {
    const absl::StatusOr<geometry::PnPProblem> checked =
        ProblemFromRequest(frame.request(), InputLimits{.max_points = INT_MAX});
    if (!checked.ok()) return checked.status();
  }
  std::lock_guard lock(state_->send_mu);
  if (state_->send_closed.load()) return Closed();
  frame.set_sequence(++state_->sequence);
  if (!state_->call->Write(frame)) {
    state_->send_closed.store(true);
    return Closed();
  }
  return state_->sequence;
}

absl::StatusOr<uint64_t> PoseStream::SendEvents(std::span<const Event> events) {
  if (events.empty()) return absl::InvalidArgumentError("events: none to send");
  uint64_t last = 0;
  // One sender at a time: the first chunk's fields go with the first chunk sent.
  for (size_t begin = 0; begin < events.size(); begin += kEventsPerChunk) {
    const std::span<const Event> part =
        events.subspan(begin, std::min(kEventsPerChunk, events.size() - begin));
    v1::PoseFrame frame;
    v1::EventChunk& chunk = *frame.mutable_events();
    const bool first = [&] {
      std::lock_guard lock(state_->send_mu);
      return !state_->events_started;
    }();
    if (first) {
      chunk.set_model(state_->options.model);
      *chunk.mutable_options() = ToProto(state_->options.solve);
      chunk.set_stride(state_->options.stride);
    }
    v1::PackedEvents& packed = *chunk.mutable_packed();
    const int n = static_cast<int>(part.size());
    packed.mutable_t_us()->Reserve(n);
    packed.mutable_x()->Reserve(n);
    packed.mutable_y()->Reserve(n);
    packed.mutable_on()->Reserve(n);
    for (const Event& e : part) {
      packed.add_t_us(e.t_us);
      packed.add_x(e.x);
      packed.add_y(e.y);
      packed.add_on(e.on);
    }
    absl::StatusOr<uint64_t> sent = Send(std::move(frame));
    if (!sent.ok()) return sent.status();
    {
      std::lock_guard lock(state_->send_mu);
      state_->events_started = true;
    }
    last = *sent;
  }
  return last;
}

absl::Status PoseStream::CloseSend() {
  std::lock_guard lock(state_->send_mu);
  if (state_->send_closed.exchange(true)) return absl::OkStatus();
  if (!state_->call->WritesDone()) return Closed();
  return absl::OkStatus();
}

std::optional<Result> PoseStream::Read() {
  std::lock_guard lock(state_->read_mu);
  if (state_->read_ended) return std::nullopt;
  v1::PoseResult answer;
  if (!state_->call->Read(&answer)) {
    state_->read_ended = true;
    return std::nullopt;
  }
  return FromProto(std::move(answer));
}

absl::Status PoseStream::Finish() {
  // gRPC's Finish waits for the daemon's end of the stream: half-close first (after any Send
  // in progress), and drain what was not read (after any Read in progress).
  CloseSend().IgnoreError();
  std::scoped_lock lock(state_->send_mu, state_->read_mu);
  if (state_->finished.has_value()) return *state_->finished;
  v1::PoseResult unread;
  while (!state_->read_ended && state_->call->Read(&unread)) {
  }
  state_->read_ended = true;
  state_->finished = FromGrpc(state_->call->Finish());
  return *state_->finished;
}

void PoseStream::Cancel() { state_->context.TryCancel(); }

}  // namespace neuropose::client
