#include "server/pose_service.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "backends/registry.h"
#include "base/mutex.h"
#include "base/status_macros.h"
#include "neuropose/version.h"

namespace neuropose::server {
namespace {

// Messages made valid UTF-8 here too: clients in other languages decode them as text.
grpc::Status ToGrpc(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), ValidUtf8(status.message()));
}

std::string Header(const grpc::CallbackServerContext* context, const char* name) {
  const auto& metadata = context->client_metadata();
  auto it = metadata.find(name);
  if (it == metadata.end()) return "";
  return std::string(it->second.data(), it->second.size());
}

absl::Time DeadlineOf(const grpc::CallbackServerContext* context) {
  const auto deadline = context->deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return absl::InfiniteFuture();
  return absl::FromChrono(deadline);
}

double MsSince(absl::Time start) { return absl::ToDoubleMilliseconds(absl::Now() - start); }

// False when the bytes are not a `Message`.
template <typename Message>
bool ParseRaw(const grpc::ByteBuffer& raw, Message& message) {
  grpc::ByteBuffer copy(raw);  // Deserialize consumes its buffer; copies share the slices
  return grpc::SerializationTraits<Message>::Deserialize(&copy, &message).ok();
}

template <typename Message>
void SerializeRaw(const Message& message, grpc::ByteBuffer& out) {
  bool own_buffer = false;
  grpc::SerializationTraits<Message>::Serialize(message, &out, &own_buffer);
}

// The listings' answer: the caller's identity checked and its request parsed (INVALID_ARGUMENT
// naming the message otherwise), then `fill` builds the response; counted in the metrics as
// every call is.
template <typename Request, typename Response, typename Fill>
grpc::ServerUnaryReactor* AnswerListing(PoseServiceImpl& service, const char* rpc,
                                        grpc::CallbackServerContext* context,
                                        const grpc::ByteBuffer* raw_request,
                                        grpc::ByteBuffer* raw_response, Fill fill) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::StatusOr<ClientIdentity> identity = service.Authenticate(context);
  Request request;
  absl::Status status;
  if (!identity.ok()) {
    status = identity.status();
  } else if (!ParseRaw(*raw_request, request)) {
    status = absl::InvalidArgumentError(
        absl::StrCat("the request's ", raw_request->Length(), " bytes are not a ",
                     Request::descriptor()->full_name(), " (protobuf): check the client's proto"));
  } else {
    Response response;
    fill(response);
    SerializeRaw(response, *raw_response);
  }
  service.metrics().RecordRequest(rpc, kNoBackend, status);
  reactor->Finish(ToGrpc(status));
  return reactor;
}

// One SolvePnP call: authenticate, admit, wait for the queue's callback, finish.
class SolveReactor final : public grpc::ServerUnaryReactor {
 public:
  SolveReactor(PoseServiceImpl& service, grpc::CallbackServerContext* context,
               const grpc::ByteBuffer* raw_request, grpc::ByteBuffer* raw_response)
      : service_(service), raw_response_(raw_response), start_(absl::Now()) {
    absl::StatusOr<ClientIdentity> identity = service.Authenticate(context);
    if (!identity.ok()) {
      Reject(identity.status());
      return;
    }
    v1::SolveRequest request;
    if (!ParseRaw(*raw_request, request)) {
      Reject(absl::InvalidArgumentError(absl::StrCat(
          "the request's ", raw_request->Length(),
          " bytes are not a neuropose.v1.SolveRequest (protobuf): check the client's proto")));
      return;
    }
    response_.set_id(request.id());
    response_.set_requested_backend(request.options().backend());
    if (request.options().track()) {
      Reject(absl::InvalidArgumentError(
          "options.track: tracking needs StreamPoses, where the stream keeps the track's state"));
      return;
    }
    absl::StatusOr<PoseServiceImpl::Admission> admission =
        service.Admit(*identity, request, DeadlineOf(context));
    if (!admission.ok()) {
      Reject(admission.status());
      return;
    }
    correspondences_ = static_cast<int>(admission->problem.points2d.size());
    backends::SolveJob job{.problem = std::move(admission->problem),
                           .seed = admission->seed,
                           .network = admission->network};
    // A fast job with a worker free and no one waiting is answered from this thread: no
    // hand-off to a worker and back, and Finish before the handler returns, gRPC's cheapest.
    if (std::optional<JobOutcome> outcome = service.SolveInlineIfIdle(admission->spec, job)) {
      OnJobDone(*std::move(outcome));
      return;
    }
    scheduler::AccessQueue* queue = &service.queue();
    scheduler::JobId id = 0;
    bool cancel_now = false;
    {
      base::MutexLock lock(&mu_);
      absl::StatusOr<scheduler::JobId> submitted =
          service.SubmitSolve(std::move(admission->spec), std::move(job),
                              [this](JobOutcome outcome) { OnJobDone(std::move(outcome)); });
      if (!submitted.ok()) {
        Reject(submitted.status());
        return;
      }
      id = job_id_ = *submitted;
      submitted_ = true;
      cancel_now = cancelled_;
    }
    // From here `this` may already be gone (the job can finish and the call end at any time).
    if (cancel_now) queue->Cancel(id);
  }

  void OnCancel() override {
    scheduler::JobId id = 0;
    {
      base::MutexLock lock(&mu_);
      cancelled_ = true;
      if (!submitted_) return;
      id = job_id_;
    }
    // The caller is gone: a queued job is withdrawn (its callback finishes the call); a
    // running one finishes and its result is discarded by gRPC.
    service_.queue().Cancel(id);
  }

  void OnDone() override { delete this; }

 private:
  void Reject(const absl::Status& status) {
    service_.metrics().RecordRequest("SolvePnP", kNoBackend, status);
    Finish(ToGrpc(status));
  }

  void OnJobDone(JobOutcome outcome) {
    grpc::Status status;
    {
      base::MutexLock lock(&mu_);  // waits for the constructor to have stored the id
      service_.metrics().RecordJob(outcome, correspondences_);
      service_.metrics().RecordRequest("SolvePnP", outcome.pool.empty() ? kNoBackend : outcome.pool,
                                       outcome.result.status());
      FillResult(outcome, MsSince(start_), response_);
      SerializeRaw(response_, *raw_response_);
      status = ToGrpc(outcome.result.status());
    }
    // Last: OnDone, which deletes this, may follow at once on another thread.
    Finish(status);
  }

  PoseServiceImpl& service_;
  grpc::ByteBuffer* raw_response_;
  const absl::Time start_;
  // The constructor fills these before the job can finish; the lock orders that hand-over.
  base::Mutex mu_;
  v1::PoseResult response_ ABSL_GUARDED_BY(mu_);
  int correspondences_ ABSL_GUARDED_BY(mu_) = 0;
  bool submitted_ ABSL_GUARDED_BY(mu_) = false;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  scheduler::JobId job_id_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace

// One StreamPoses call. Frames are numbered in arrival order and answered in that order; at most
// stream_window() of them are read and unanswered at once, and no read is started beyond that,
// so flow control slows a sender that outpaces the backends.
class PoseStreamReactor final : public grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  PoseStreamReactor(PoseServiceImpl& service, grpc::CallbackServerContext* context)
      : service_(service), context_(context) {}

  // Called by the method handler once the service has admitted the stream.
  void Start(const ClientIdentity& identity) {
    base::MutexLock lock(&mu_);
    if (finished_) return;  // a drain that began meanwhile already ended the call
    if (service_.draining()) {
      return EndCall(
          grpc::Status(grpc::StatusCode::UNAVAILABLE, "the daemon is draining; retry elsewhere"));
    }
    identity_ = identity;
    last_activity_ = absl::Now();
    StartReading();
  }

  // Ends the call at once with `status`; for the method handler.
  void Reject(const grpc::Status& status) {
    base::MutexLock lock(&mu_);
    if (!finished_) EndCall(status);
  }

  // Stops reading. Returns the status to Finish with now, if the stream has nothing left to
  // answer; the caller must then call Finish (outside its locks: OnDone may run inline).
  std::optional<grpc::Status> Drain() {
    base::MutexLock lock(&mu_);
    draining_ = true;
    return TakeFinish();
  }

  // When the stream has waited for a frame for longer than `timeout` with nothing in flight:
  // marks it finished and returns the status to Finish with (as Drain does).
  std::optional<grpc::Status> TakeIdleFinish(absl::Time now, absl::Duration timeout) {
    base::MutexLock lock(&mu_);
    if (finished_ || !reading_ || feeding_ || writing_ || in_flight_ > 0 || outstanding_jobs_ > 0 ||
        now - last_activity_ < timeout) {
      return std::nullopt;
    }
    finished_ = true;
    const absl::Status idle = absl::DeadlineExceededError(absl::StrCat(
        "no frame for ", absl::FormatDuration(now - last_activity_),
        " (streams.idle_timeout_ms): the stream was ended to free its slot; open a new one"));
    service_.metrics().RecordRequest("StreamPoses", kNoBackend, idle);
    service_.metrics().BudgetRefused("idle_timeout_ms");
    return ToGrpc(idle);
  }

  void OnReadDone(bool ok) override {
    base::MutexLock lock(&mu_);
    reading_ = false;
    last_activity_ = absl::Now();
    // A frame that arrives after the call was finished (drain) is not taken: the client saw
    // the final status and resends what has no answer.
    if (finished_) return;
    if (!ok) {
      reads_done_ = true;
      return MaybeFinish();
    }
    frame_.Clear();
    if (!ParseRaw(read_buffer_, frame_)) {
      FailFrame(absl::InvalidArgumentError(
          absl::StrCat("frame ", next_index_, " of this stream (", read_buffer_.Length(),
                       " bytes) is not a neuropose.v1.PoseFrame (protobuf); it was skipped")));
    } else if (frame_.has_events() && frame_.has_request()) {
      FailFrame(absl::InvalidArgumentError(
          "a frame carries either `request` or `events`, not both; it was skipped"));
    } else if (frame_.has_events()) {
      ReadEvents();
    } else {
      const uint64_t index = next_index_++;
      ++in_flight_;
      Slot& slot = slots_[index];
      slot.start = absl::Now();
      slot.result.set_sequence(frame_.sequence());
      slot.result.set_id(frame_.request().id());
      slot.result.set_requested_backend(frame_.request().options().backend());
      absl::Status admitted = AdmitFrame(index, slot);
      if (!admitted.ok()) FailSlot(slot, admitted);
    }
    ReadIfRoom();
    TryWrite();
  }

  void OnWriteDone(bool ok) override {
    base::MutexLock lock(&mu_);
    writing_ = false;
    --in_flight_;
    if (!ok) {
      // The client went away: nothing more can be delivered.
      CancelQueued();
    }
    ReadIfRoom();
    TryWrite();
    MaybeFinish();
  }

  void OnCancel() override {
    base::MutexLock lock(&mu_);
    CancelQueued();
    MaybeFinish();
  }

  void OnDone() override {
    std::shared_ptr<EventStream> events;
    {
      base::MutexLock lock(&mu_);
      events = std::move(events_);
    }
    if (events != nullptr) {
      // Unmapping up to a sensor's worth of touched frame pages takes milliseconds: not on a
      // callback thread. The reservation returns with it.
      PoseServiceImpl& service = service_;
      service.feed_threads().Post([&service, events = std::move(events)]() mutable {
        events.reset();
        service.metrics().SetFrameMemory(service.frame_memory()->total_bytes());
      });
    }
    service_.StreamEnded(this);
    delete this;
  }

 private:
  struct Slot {
    v1::PoseResult result;
    bool ready = false;
    bool queued = false;
    scheduler::JobId job = 0;
    int correspondences = 0;
    absl::Time start;
    std::shared_ptr<StackJobState> stack;  // event input: the stack and SPose's output
    bool tracked = false;
  };

  // What a tracked stream follows, fixed by its first frame.
  enum class TrackedInput { kNone, kCorrespondences, kEvents };

  // A tracked frame's job waiting for the stream's job before it (SubmitJob), or an empty
  // stack's miss, which the track hears of in the same order.
  struct HeldJob {
    uint64_t index = 0;
    scheduler::JobSpec spec;
    backends::SolveJob job;
    std::optional<int64_t> missed_t_us;  // set: an empty stack, answered with `missed`
    absl::Status missed;
  };

  // The tracking checks of a correspondence frame (the first one fixes the stream's choice,
  // object and timing); on success the frame's job is tracked when the stream is.
  absl::Status CheckTracking(const geometry::PnPProblem& problem)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const bool wants = frame_.request().options().track();
    const std::optional<int64_t> t_us =
        frame_.has_t_us() ? std::optional<int64_t>(frame_.t_us()) : std::nullopt;
    if (!tracking_decided_) {
      tracking_decided_ = true;
      if (!wants) return absl::OkStatus();
      tracker_ = std::make_shared<tracking::PoseTracker>();
      tracked_input_ = TrackedInput::kCorrespondences;
      return track_checks_.Check(problem.points3d, t_us);
    }
    if (wants != (tracker_ != nullptr)) {
      return absl::FailedPreconditionError(
          tracker_ ? "options.track: this stream is tracked (its first frame asked for it); "
                     "open another stream for untracked frames"
                   : "options.track: this stream is not tracked (its first frame did not ask); "
                     "open a new stream to track");
    }
    if (!tracker_) return absl::OkStatus();
    if (tracked_input_ != TrackedInput::kCorrespondences) {
      return absl::FailedPreconditionError(absl::StrCat(
          "this stream tracks the event stacks of model '", events_ ? events_->model().name : "",
          "'; a correspondence frame is another input: open a stream per object"));
    }
    return track_checks_.Check(problem.points3d, t_us);
  }

  void FailSlot(Slot& slot, const absl::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    service_.metrics().RecordRequest("StreamPoses", kNoBackend, status);
    SetStatus(status, slot.result);
    slot.ready = true;
  }

  // A frame refused as a whole: one answer, echoing what could be read of it.
  void FailFrame(const absl::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const uint64_t index = next_index_++;
    ++in_flight_;
    Slot& slot = slots_[index];
    slot.result.set_sequence(frame_.sequence());
    FailSlot(slot, status);
  }

  // The checks every frame passes before its work is queued.
  absl::Status CheckFrame() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (cancelled_) return absl::CancelledError("the stream was cancelled");
    if (draining_) return absl::UnavailableError("the daemon is draining; retry elsewhere");
    if (has_sequence_ && frame_.sequence() <= last_sequence_) {
      return absl::InvalidArgumentError(
          absl::StrCat("sequence ", frame_.sequence(), " does not follow ", last_sequence_));
    }
    has_sequence_ = true;
    last_sequence_ = frame_.sequence();
    return absl::OkStatus();
  }

  // An event chunk: one slot per stack it completes (none is possible), or one slot with the
  // chunk's error.
  void ReadEvents() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const v1::EventChunk& chunk = frame_.events();
    absl::Status status = CheckFrame();
    if (status.ok() && tracker_ && tracked_input_ == TrackedInput::kCorrespondences) {
      status = absl::FailedPreconditionError(
          "this stream tracks correspondence frames; event chunks are another input: open a "
          "stream per object");
    }
    if (status.ok() && events_ == nullptr) {
      if (!events_refused_.ok() && chunk.model().empty()) {
        status = absl::FailedPreconditionError(
            absl::StrCat("this stream has no model: its first event chunk was refused (",
                         events_refused_.message(), ")"));
      } else {
        const char* refused_by = nullptr;
        absl::StatusOr<std::unique_ptr<EventStream>> created = EventStream::Create(
            chunk, service_.models(), {service_.stack_memory(), service_.frame_memory()},
            identity_.client, &refused_by);
        if (created.ok()) {
          events_ = *std::move(created);
          event_options_ = chunk.options();
          StartEventTracking();
        } else {
          status = events_refused_ = created.status();
          if (refused_by != nullptr) service_.metrics().BudgetRefused(refused_by);
        }
        service_.metrics().SetFrameMemory(service_.frame_memory()->total_bytes());
      }
    }
    if (!status.ok()) return AnswerChunk(chunk, frame_.sequence(), status);
    // Fed on a feed thread, so that this callback thread stays free for other calls (see
    // FeedThreads); the stream reads its next frame once this one is fed.
    feeding_ = true;
    auto fed_chunk = std::make_shared<v1::EventChunk>(std::move(*frame_.mutable_events()));
    service_.feed_threads().Post(
        [this, stream = events_.get(), fed_chunk, sequence = frame_.sequence()] {
          bool cancelled;
          {
            base::MutexLock lock(&mu_);
            cancelled = cancelled_;
          }
          // A stream cancelled while its chunk waited is not fed (its client is gone).
          OnChunkFed(*fed_chunk, sequence,
                     cancelled ? absl::CancelledError("the stream was cancelled")
                               : stream->Feed(*fed_chunk));
        });
  }

  // On a feed thread (not a gRPC reaction): Finish is called after mu_ is released, as in
  // OnJobDone. The stream's EventStream stays while feeding_ holds its Finish off.
  void OnChunkFed(const v1::EventChunk& chunk, uint64_t sequence,
                  absl::StatusOr<EventStream::Fed> fed) {
    std::optional<grpc::Status> finish;
    {
      base::MutexLock lock(&mu_);
      feeding_ = false;
      last_activity_ = absl::Now();  // the wait for a feed thread is not the client's idleness
      // A cancelled stream queues nothing more; its stacks go back to the budgets here.
      if (cancelled_) fed = absl::CancelledError("the stream was cancelled");
      AnswerChunk(chunk, sequence, std::move(fed));
      ReadIfRoom();
      TryWrite();
      finish = TakeFinish();
    }
    if (finish) Finish(*finish);
  }

  // A fed chunk's answers: one slot per stack it completed, or one with its error.
  void AnswerChunk(const v1::EventChunk& chunk, uint64_t sequence,
                   absl::StatusOr<EventStream::Fed> fed) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    absl::Status status;
    if (fed.ok() && fed->dropped > 0) {
      status = absl::ResourceExhaustedError(absl::StrCat(
          "this chunk completed more than ", EventStream::kMaxStacksPerChunk,
          " stacks with events; ", fed->dropped, " were dropped: send shorter chunks"));
    } else if (fed.ok() && fed->over_budget > 0) {
      status = absl::ResourceExhaustedError(absl::StrCat(
          fed->over_budget, " stack(s) of this chunk were dropped: ", fed->budget.message()));
      service_.metrics().BudgetRefused(fed->budget_key);
    } else if (fed.ok() && fed->late_events > 0 && fed->late_events == fed->chunk_events) {
      status = absl::FailedPreconditionError(absl::StrCat(
          "all ", fed->late_events,
          " events of this chunk are older than the stack in progress (time went back); they "
          "were dropped"));
    }
    service_.metrics().SetStackMemory(service_.stack_memory()->total_bytes());
    if (!fed.ok() || !status.ok()) {
      const uint64_t index = next_index_++;
      ++in_flight_;
      Slot& slot = slots_[index];
      slot.result.set_sequence(sequence);
      slot.result.set_requested_backend(chunk.options().backend());
      FailSlot(slot, fed.ok() ? status : fed.status());
      if (!fed.ok()) return;
    }
    for (EventStream::Completed& done : fed->completed) {
      const uint64_t index = next_index_++;
      ++in_flight_;
      Slot& slot = slots_[index];
      slot.start = absl::Now();
      slot.result.set_sequence(sequence);
      slot.result.set_id(absl::StrCat(events_->model().name, "/", done.first_index));
      slot.result.set_requested_backend(event_options_.backend());
      v1::StackInfo& info = *slot.result.mutable_stack();
      info.set_model(events_->model().name);
      info.set_index(static_cast<uint64_t>(done.first_index));
      info.set_start_t_us(done.start_t_us);
      info.set_end_t_us(done.end_t_us);
      if (done.stack != nullptr) info.set_events(static_cast<uint64_t>(done.stack->info().events));
      if (done.stack == nullptr) {
        const absl::Status empty = absl::FailedPreconditionError(absl::StrCat(
            done.last_index == done.first_index
                ? absl::StrCat("stack ", done.first_index)
                : absl::StrCat("stacks ", done.first_index, "..", done.last_index),
            " (", done.start_t_us, "..", done.end_t_us, " us) had no events: no pose"));
        if (tracker_ && tracked_input_ == TrackedInput::kEvents) {
          // An empty stack: the object is out of view (or still); the track coasts, then ends.
          // The track hears of it in order, after the stacks before it.
          if (outstanding_jobs_ > 0) {
            held_.push_back({.index = index, .missed_t_us = done.end_t_us, .missed = empty});
            continue;
          }
          slot.result.set_track(TrackStateToProto(tracker_->Missed(done.end_t_us)));
        }
        FailSlot(slot, empty);
        continue;
      }
      auto state = std::make_shared<StackJobState>();
      state->served = events_->served();
      state->stack = std::move(done.stack);
      state->options.threshold_px = service_.default_threshold_px();
      state->options.seed = event_options_.seed();
      slot.stack = state;
      slot.correspondences = static_cast<int>(events_->model().points3d.size());
      absl::Status admitted = SubmitStack(index, slot, std::move(state), done.end_t_us);
      if (!admitted.ok()) FailSlot(slot, admitted);
    }
  }

  // The first event chunk's tracking choice: like a correspondence frame's, it fixes the
  // stream's.
  void StartEventTracking() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (tracking_decided_) return;
    tracking_decided_ = true;
    if (event_options_.track()) {
      tracker_ = std::make_shared<tracking::PoseTracker>();
      tracked_input_ = TrackedInput::kEvents;
    }
  }

  absl::Status SubmitStack(uint64_t index, Slot& slot, std::shared_ptr<StackJobState> state,
                           int64_t end_t_us) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    ASSIGN_OR_RETURN(scheduler::JobSpec spec,
                     service_.JobSpecFor(identity_, event_options_, DeadlineOf(context_)));
    // The front stage supplies the problem.
    backends::SolveJob job{.seed = event_options_.seed(),
                           .network = event_options_.network(),
                           .front_stage = MakeSPoseFrontStage(
                               std::move(state), service_.host_cpu_power().watts_per_core)};
    if (tracker_ && tracked_input_ == TrackedInput::kEvents) {
      slot.tracked = true;
      job.tracker = tracker_;
      job.t_us = end_t_us;
    }
    return SubmitJob(index, slot, std::move(spec), std::move(job));
  }

  absl::Status AdmitFrame(uint64_t index, Slot& slot) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    RETURN_IF_ERROR(CheckFrame());
    ASSIGN_OR_RETURN(PoseServiceImpl::Admission admission,
                     service_.Admit(identity_, frame_.request(), DeadlineOf(context_)));
    RETURN_IF_ERROR(CheckTracking(admission.problem));
    slot.correspondences = static_cast<int>(admission.problem.points2d.size());
    slot.tracked = tracker_ != nullptr;
    backends::SolveJob job{.problem = std::move(admission.problem),
                           .seed = admission.seed,
                           .network = admission.network};
    if (tracker_) {
      job.tracker = tracker_;
      if (frame_.has_t_us()) job.t_us = frame_.t_us();
    }
    if (Paced()) {
      if (std::optional<JobOutcome> outcome = service_.SolveInlineIfIdle(admission.spec, job)) {
        AnswerJob(slot, *std::move(outcome));
        return absl::OkStatus();
      }
    }
    return SubmitJob(index, slot, std::move(admission.spec), std::move(job));
  }

  // Whether the frame just read may run inline (AccessQueue::RunInlineIfIdle): every earlier
  // frame's answer is out (its slot went to the writer), and this one came at least kPacedGap
  // after the last answer went out, as from a sender that waits for each answer or sends at a
  // camera's rate. A sender whose frames queue up in the transport gets them solved side by
  // side on the pool's workers instead: inline, this thread would solve them one by one.
  bool Paced() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    static constexpr absl::Duration kPacedGap = absl::Milliseconds(1);
    return outstanding_jobs_ == 0 && slots_.size() == 1 &&
           absl::Now() - last_answer_out_ >= kPacedGap;
  }

  // Queues slot `index`'s job; a tracked one waits while another of the stream's is out, so
  // that each frame is solved from the pose its predecessor left in the track (frames sent
  // back to back would otherwise run at once on the pool's workers, each predicted from an
  // older pose). At most the stream's window of frames wait.
  absl::Status SubmitJob(uint64_t index, Slot& slot, scheduler::JobSpec spec,
                         backends::SolveJob job) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (slot.tracked && outstanding_jobs_ > 0) {
      held_.push_back({.index = index, .spec = std::move(spec), .job = std::move(job)});
      return absl::OkStatus();
    }
    return QueueJob(index, slot, std::move(spec), std::move(job));
  }

  // The next held tracked job, once none of the stream's is out; one that cannot be queued
  // is answered with why, and the next is tried.
  void SubmitHeld() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    while (outstanding_jobs_ == 0 && !held_.empty()) {
      HeldJob next = std::move(held_.front());
      held_.pop_front();
      Slot& slot = slots_[next.index];
      if (next.missed_t_us) {
        slot.result.set_track(TrackStateToProto(tracker_->Missed(*next.missed_t_us)));
        FailSlot(slot, next.missed);
        continue;
      }
      const absl::Status queued =
          cancelled_ ? absl::CancelledError("the stream was cancelled")
                     : QueueJob(next.index, slot, std::move(next.spec), std::move(next.job));
      if (!queued.ok()) FailSlot(slot, queued);
    }
  }

  // The queue never calls back from inside Submit, so holding mu_ here is safe.
  absl::Status QueueJob(uint64_t index, Slot& slot, scheduler::JobSpec spec, backends::SolveJob job)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    ASSIGN_OR_RETURN(
        scheduler::JobId id,
        service_.SubmitSolve(std::move(spec), std::move(job), [this, index](JobOutcome outcome) {
          OnJobDone(index, std::move(outcome));
        }));
    slot.queued = true;
    slot.job = id;
    ++outstanding_jobs_;
    return absl::OkStatus();
  }

  // On a worker thread (not a gRPC reaction): Finish is called after mu_ is released, because
  // OnDone, which deletes this, may run as soon as it is.
  void OnJobDone(uint64_t index, JobOutcome outcome) {
    std::optional<grpc::Status> finish;
    {
      base::MutexLock lock(&mu_);
      --outstanding_jobs_;
      Slot& slot = slots_[index];
      slot.queued = false;
      AnswerJob(slot, std::move(outcome));
      SubmitHeld();
      TryWrite();
      finish = TakeFinish();
    }
    if (finish) Finish(*finish);
  }

  // Fills the slot's answer from its job's outcome and marks it ready to write.
  void AnswerJob(Slot& slot, JobOutcome outcome) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    service_.metrics().RecordJob(outcome, slot.correspondences);
    service_.metrics().RecordRequest(
        "StreamPoses", outcome.pool.empty() ? kNoBackend : outcome.pool, outcome.result.status());
    if (slot.stack && outcome.result.ok()) {
      pipeline::InliersToLandmarks(slot.stack->used, outcome.result->inliers);
    }
    FillResult(outcome, absl::ToDoubleMilliseconds(absl::Now() - slot.start), slot.result);
    if (slot.tracked && !outcome.track) slot.result.set_track(v1::LOST);  // it never ran
    if (slot.stack) {
      FillStackResult(*slot.stack, slot.result);
      slot.stack.reset();  // its stack's bytes go back to the budgets once the job lets go too
      service_.metrics().SetStackMemory(service_.stack_memory()->total_bytes());
    }
    slot.ready = true;
  }

  void StartReading() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    reading_ = true;
    StartRead(&read_buffer_);
  }

  // Reads the next frame when the window has room and nothing else holds the read back: one
  // read at a time, and none while a chunk is fed (its answers are not yet counted).
  void ReadIfRoom() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (!reading_ && !feeding_ && !reads_done_ && !cancelled_ && !draining_ && !finished_ &&
        in_flight_ < service_.stream_window()) {
      StartReading();
    }
  }

  void TryWrite() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (writing_ || finished_ || cancelled_) return;
    auto it = slots_.find(next_write_);
    if (it == slots_.end() || !it->second.ready) return;
    write_buffer_.Clear();
    SerializeRaw(it->second.result, write_buffer_);
    slots_.erase(it);
    ++next_write_;
    last_answer_out_ = absl::Now();
    writing_ = true;
    StartWrite(&write_buffer_);
  }

  // Withdraws this stream's queued jobs. Their callbacks come from inside Cancel, and take
  // mu_, so it is released around each call.
  void CancelQueued() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    cancelled_ = true;
    held_.clear();  // nothing of them is queued, and the call ends CANCELLED
    std::vector<scheduler::JobId> queued;
    for (const auto& [index, slot] : slots_) {
      if (slot.queued) queued.push_back(slot.job);
    }
    mu_.Unlock();
    for (scheduler::JobId id : queued) service_.queue().Cancel(id);
    mu_.Lock();
  }

  // The status to end the call with when nothing is left to read, write or wait for; marks
  // the call finished so that nobody else finishes it.
  // A read may still be outstanding: gRPC completes it with ok = false after Finish.
  std::optional<grpc::Status> TakeFinish() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_ || writing_ || feeding_ || outstanding_jobs_ > 0) return std::nullopt;
    std::optional<grpc::Status> status;
    if (cancelled_) {
      status = grpc::Status::CANCELLED;
    } else if (in_flight_ > 0) {
      return std::nullopt;
    } else if (reads_done_) {
      status = grpc::Status::OK;
    } else if (reading_ && !draining_) {
      return std::nullopt;
    } else if (draining_) {
      status = grpc::Status(grpc::StatusCode::UNAVAILABLE,
                            "the daemon is shutting down; frames without an answer were not "
                            "taken: resend them elsewhere");
    }
    if (status) finished_ = true;
    return status;
  }

  // Inside a gRPC reaction, which holds the call alive until it returns.
  void MaybeFinish() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (std::optional<grpc::Status> status = TakeFinish()) Finish(*status);
  }

  void EndCall(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    finished_ = true;
    Finish(status);
  }

  PoseServiceImpl& service_;
  grpc::CallbackServerContext* context_;
  base::Mutex mu_;
  ClientIdentity identity_ ABSL_GUARDED_BY(mu_);
  grpc::ByteBuffer read_buffer_ ABSL_GUARDED_BY(mu_);
  v1::PoseFrame frame_ ABSL_GUARDED_BY(mu_);  // read_buffer_, parsed
  grpc::ByteBuffer write_buffer_ ABSL_GUARDED_BY(mu_);
  std::unique_ptr<EventStream> events_ ABSL_GUARDED_BY(mu_);  // from the first event chunk
  bool feeding_ ABSL_GUARDED_BY(mu_) = false;  // a chunk is on a feed thread (OnChunkFed)
  v1::SolveOptions event_options_ ABSL_GUARDED_BY(mu_);
  absl::Status events_refused_
      ABSL_GUARDED_BY(mu_);  // why the stream's first event chunk was refused
  std::map<uint64_t, Slot> slots_ ABSL_GUARDED_BY(mu_);
  uint64_t next_index_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t next_write_ ABSL_GUARDED_BY(mu_) = 0;
  int in_flight_ ABSL_GUARDED_BY(mu_) = 0;
  int outstanding_jobs_ ABSL_GUARDED_BY(mu_) = 0;
  // Invariant: not empty only while outstanding_jobs_ > 0, whose completion submits them.
  std::deque<HeldJob> held_ ABSL_GUARDED_BY(mu_);
  // Tracking (SolveOptions.track), decided by the stream's first frame.
  bool tracking_decided_ ABSL_GUARDED_BY(mu_) = false;
  std::shared_ptr<tracking::PoseTracker> tracker_ ABSL_GUARDED_BY(mu_);  // null: untracked
  TrackedInput tracked_input_ ABSL_GUARDED_BY(mu_) = TrackedInput::kNone;
  tracking::TrackedFrameChecks track_checks_ ABSL_GUARDED_BY(mu_);
  bool has_sequence_ ABSL_GUARDED_BY(mu_) = false;
  uint64_t last_sequence_ ABSL_GUARDED_BY(mu_) = 0;
  absl::Time last_activity_ ABSL_GUARDED_BY(mu_);    // the last frame read, or the start
  absl::Time last_answer_out_ ABSL_GUARDED_BY(mu_);  // the last answer handed to the writer
  bool reading_ ABSL_GUARDED_BY(mu_) = false;
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool reads_done_ ABSL_GUARDED_BY(mu_) = false;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  bool draining_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
};

PoseServiceImpl::PoseServiceImpl(const DaemonConfig& config, scheduler::AccessQueue* queue,
                                 const SolveJobs* solve_jobs, ServiceMetrics* metrics,
                                 ServedModels models)
    : config_(config),
      limits_{.max_points = config.max_points, .default_threshold_px = config.default_threshold_px},
      authenticator_(config.tokens),
      queue_(queue),
      solve_jobs_(solve_jobs),
      metrics_(metrics),
      models_(std::move(models)),
      stack_memory_(StackMemoryLedger::ForStacks(int64_t{config.max_stack_mib_per_stream} << 20,
                                                 int64_t{config.max_stack_mib_per_client} << 20,
                                                 int64_t{config.max_stack_mib} << 20)),
      frame_memory_(StackMemoryLedger::ForFrames(int64_t{config.max_frame_mib_per_client} << 20,
                                                 int64_t{config.max_frame_mib} << 20)),
      // One per core, up to 4: feeding is the only work on them.
      feed_threads_(static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 4u))) {
  if (config_.stream_idle_timeout_ms > 0) {
    // Checks a few times per timeout, at most once a second.
    const absl::Duration period =
        absl::Milliseconds(std::clamp(config_.stream_idle_timeout_ms / 4, 10, 1000));
    reaper_ =
        std::make_unique<base::PeriodicThread>("np-reaper", period, [this] { ReapIdleStreams(); });
  }
}

PoseServiceImpl::~PoseServiceImpl() {
  reaper_.reset();  // before the members ReapIdleStreams reads
}

absl::StatusOr<ClientIdentity> PoseServiceImpl::Authenticate(
    grpc::CallbackServerContext* context) const {
  return authenticator_.Authenticate(Header(context, "authorization"),
                                     Header(context, kClientHeader), context->peer());
}

absl::StatusOr<scheduler::JobSpec> PoseServiceImpl::JobSpecFor(const ClientIdentity& identity,
                                                               const v1::SolveOptions& options,
                                                               absl::Time rpc_deadline) const {
  const std::string& backend = options.backend();
  if (!backend.empty() && backend != scheduler::kAnyBackend) {
    const std::vector<std::string> known = backends::BackendNames();
    if (std::find(known.begin(), known.end(), backend) == known.end()) {
      return absl::InvalidArgumentError(absl::StrCat("options.backend: unknown backend '",
                                                     backend.substr(0, 64),
                                                     "'; ListBackends names those served"));
    }
  }
  if (const std::string& network = options.network();
      !network.empty() && network != "paper" && network != "v2") {
    return absl::InvalidArgumentError(absl::StrCat("options.network: unknown network '",
                                                   network.substr(0, 64),
                                                   "'; known: paper, v2 (empty: the pool's own)"));
  }
  if (!options.network().empty() && !backend.empty() && backend != scheduler::kAnyBackend &&
      !backends::IsNetworkBackend(backend)) {
    return absl::InvalidArgumentError(
        absl::StrCat("options.network: '", backend, "' is a classical solver and runs no network"));
  }
  const int priority =
      options.priority() == 0 ? config_.default_priority : static_cast<int>(options.priority());
  if (options.priority() > static_cast<uint32_t>(config_.priority_levels)) {
    return absl::InvalidArgumentError(absl::StrCat("options.priority: levels are 1..",
                                                   config_.priority_levels, " (0 = default)"));
  }
  if (!identity.MayUse(priority)) {
    return absl::PermissionDeniedError(
        absl::StrCat("client '", identity.client, "' may not use priority ", priority));
  }
  scheduler::JobSpec spec;
  spec.backend = backend.empty() ? scheduler::kAnyBackend : backend;
  spec.priority = priority;
  spec.client = identity.client;
  spec.weight = identity.weight;
  spec.fallback_to_cpu = options.fallback_to_cpu();
  spec.deadline =
      std::min(rpc_deadline, absl::Now() + absl::Milliseconds(config_.default_timeout_ms));
  return spec;
}

absl::StatusOr<PoseServiceImpl::Admission> PoseServiceImpl::Admit(const ClientIdentity& identity,
                                                                  const v1::SolveRequest& request,
                                                                  absl::Time rpc_deadline) const {
  absl::StatusOr<scheduler::JobSpec> spec = JobSpecFor(identity, request.options(), rpc_deadline);
  if (!spec.ok()) return spec.status();
  absl::StatusOr<geometry::PnPProblem> problem = ProblemFromRequest(request, limits_);
  if (!problem.ok()) return problem.status();
  Admission admission;
  admission.spec = *std::move(spec);
  admission.problem = *std::move(problem);
  admission.seed = request.options().seed();
  admission.network = request.options().network();
  return admission;
}

grpc::ServerUnaryReactor* PoseServiceImpl::SolvePnP(grpc::CallbackServerContext* context,
                                                    const grpc::ByteBuffer* request,
                                                    grpc::ByteBuffer* response) {
  return new SolveReactor(*this, context, request, response);
}

grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* PoseServiceImpl::StreamPoses(
    grpc::CallbackServerContext* context) {
  auto* stream = new PoseStreamReactor(*this, context);
  {
    base::MutexLock lock(&streams_mu_);
    streams_.insert(stream);
  }
  open_streams_.fetch_add(1);
  metrics_->StreamOpened();
  absl::StatusOr<ClientIdentity> identity = Authenticate(context);
  const absl::Status admitted = identity.ok() ? AdmitStream(*identity, stream) : identity.status();
  if (!admitted.ok()) {
    metrics_->RecordRequest("StreamPoses", kNoBackend, admitted);
    stream->Reject(ToGrpc(admitted));
  } else {
    stream->Start(*identity);
  }
  return stream;
}

absl::Status PoseServiceImpl::AdmitStream(const ClientIdentity& identity,
                                          PoseStreamReactor* stream) {
  base::MutexLock lock(&streams_mu_);
  if (static_cast<int>(admitted_.size()) >= config_.max_streams) {
    metrics_->BudgetRefused("max_streams");
    return absl::ResourceExhaustedError(absl::StrCat(
        "this daemon already serves ", config_.max_streams, " streams (max_streams); retry later"));
  }
  const int per_client = std::min(config_.max_streams_per_client, config_.max_streams);
  int& held = client_streams_[identity.client];
  if (held >= per_client) {
    metrics_->BudgetRefused("max_streams_per_client");
    return absl::ResourceExhaustedError(
        absl::StrCat("client '", identity.client.substr(0, 64), "' already has ", held,
                     " open streams (streams.max_streams_per_client); end one first"));
  }
  ++held;
  admitted_.emplace(stream, identity.client);
  return absl::OkStatus();
}

void PoseServiceImpl::StreamEnded(PoseStreamReactor* stream) {
  {
    base::MutexLock lock(&streams_mu_);
    streams_.erase(stream);
    if (auto it = admitted_.find(stream); it != admitted_.end()) {
      auto client = client_streams_.find(it->second);
      if (client != client_streams_.end() && --client->second <= 0) client_streams_.erase(client);
      admitted_.erase(it);
    }
  }
  open_streams_.fetch_sub(1);
  metrics_->StreamClosed();
}

void PoseServiceImpl::ReapIdleStreams() {
  const absl::Duration timeout = absl::Milliseconds(config_.stream_idle_timeout_ms);
  const absl::Time now = absl::Now();
  // As in BeginDrain: a stream marked finished cannot end before its Finish below.
  std::vector<std::pair<PoseStreamReactor*, grpc::Status>> to_finish;
  {
    base::MutexLock lock(&streams_mu_);
    for (PoseStreamReactor* stream : streams_) {
      if (std::optional<grpc::Status> status = stream->TakeIdleFinish(now, timeout)) {
        to_finish.emplace_back(stream, *status);
      }
    }
  }
  for (auto& [stream, status] : to_finish) stream->Finish(status);
}

void PoseServiceImpl::BeginDrain() {
  draining_.store(true);
  // A stream that Drain marks finished cannot end before Finish below, so its pointer stays
  // valid after streams_mu_ is released.
  std::vector<std::pair<PoseStreamReactor*, grpc::Status>> to_finish;
  {
    base::MutexLock lock(&streams_mu_);
    for (PoseStreamReactor* stream : streams_) {
      if (std::optional<grpc::Status> status = stream->Drain()) {
        to_finish.emplace_back(stream, *status);
      }
    }
  }
  for (auto& [stream, status] : to_finish) stream->Finish(status);
}

grpc::ServerUnaryReactor* PoseServiceImpl::ListBackends(grpc::CallbackServerContext* context,
                                                        const grpc::ByteBuffer* request,
                                                        grpc::ByteBuffer* response) {
  return AnswerListing<v1::ListBackendsRequest, v1::ListBackendsResponse>(
      *this, "ListBackends", context, request, response, [&](v1::ListBackendsResponse& out) {
        out.mutable_server()->set_version(NEUROPOSE_VERSION);
        for (const scheduler::PoolState& pool : queue_->Pools()) {
          v1::BackendInfo& info = *out.add_backends();
          info.set_name(pool.name);
          info.set_kind(pool.kind);
          info.set_capacity(static_cast<uint32_t>(pool.capacity));
          info.set_busy(static_cast<uint32_t>(pool.busy));
          info.set_queue_depth(static_cast<uint32_t>(pool.queued));
          info.set_state(pool.draining || draining_ ? v1::BackendInfo::DRAINING
                                                    : v1::BackendInfo::SERVING);
          info.set_settings(pool.settings);
        }
      });
}

grpc::ServerUnaryReactor* PoseServiceImpl::ListModels(grpc::CallbackServerContext* context,
                                                      const grpc::ByteBuffer* request,
                                                      grpc::ByteBuffer* response) {
  return AnswerListing<v1::ListModelsRequest, v1::ListModelsResponse>(
      *this, "ListModels", context, request, response, [&](v1::ListModelsResponse& out) {
        for (const auto& [name, served] : models_) {
          const pipeline::PoseModel* model = &served->model();
          v1::ModelInfo& info = *out.add_models();
          info.set_name(name);
          info.set_object(model->object);
          info.set_landmarks(static_cast<uint32_t>(model->points3d.size()));
          info.set_sensor_width(static_cast<uint32_t>(model->sensor_width));
          info.set_sensor_height(static_cast<uint32_t>(model->sensor_height));
          info.set_frame_us(model->frame_us);
          info.set_frames(static_cast<uint32_t>(model->spose.network.frames));
        }
      });
}

}  // namespace neuropose::server
