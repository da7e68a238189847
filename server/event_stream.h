// Event input of StreamPoses: the SPose models a daemon serves, and one stream's event state
// (its model, decoder and stacker), fed chunk by chunk, handing out the stacks each chunk
// completes for the reactor to queue (SPose then PnP, as a job with a front stage).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/solve_job.h"
#include "cost/figures.h"
#include "events/event_decoder.h"
#include "events/event_stack.h"
#include "neuropose/v1/pose_service.pb.h"
#include "pipeline/executor_pool.h"
#include "pipeline/pose_model.h"
#include "pipeline/stack_pose.h"
#include "server/stack_memory.h"

namespace neuropose::server {

// The models served, by name, each with the pool of executors its stacks run on.
using ServedModels = std::map<std::string, std::shared_ptr<pipeline::SPoseExecutorPool>>;

// Every model under `directory` (pipeline::ListPoseModels). A directory that does not exist
// serves none; a model whose reference data is missing (e.g. a FRESH model on a machine without
// ../shared/data) is not served and named in `unavailable` with the reason; any other model
// that does not load is an error naming it.
absl::StatusOr<ServedModels> LoadServedModels(const std::string& directory,
                                              std::vector<std::string>* unavailable = nullptr);

class EventStream {
 public:
  // From a stream's first chunk: INVALID_ARGUMENT for a model not served (naming those that
  // are), or a stride of 0 after the default; RESOURCE_EXHAUSTED when the stream's frame buffer
  // at its worst case (EventStacker::MaxMemoryBytes: a hostile stream can touch every page)
  // would pass the client's or the daemon's frame budget, with that budget's key in
  // `refused_by`. The stacks the stream copies are charged to `client` in memory.stacks, its
  // frame buffer in memory.frames until the stream is destroyed.
  static absl::StatusOr<std::unique_ptr<EventStream>> Create(const v1::EventChunk& first,
                                                             const ServedModels& models,
                                                             EventMemory memory, std::string client,
                                                             const char** refused_by = nullptr);

  // Decodes one chunk and returns what it completed, oldest first: each stack with events (a
  // sparse copy, charged to the stream's budgets), at most kMaxStacksPerChunk of them (the rest
  // are counted in `dropped`), and each run of consecutive stacks without events as one entry
  // (a quiet spell gets one answer, not one per stack, and costs O(1) however long it is). A
  // stack over the stream's or the client's memory budget is counted in `over_budget`, with
  // the budget's message in `budget`. Events older than the stack in progress (time went
  // back) are dropped and counted in `late_events`. INVALID_ARGUMENT for
  // a chunk naming another model, packed arrays of unequal lengths, or RAW bytes that are not
  // EVT 2.0/3.0; after a decoding error every later chunk gets the same error (the stream's
  // byte position is lost), other streams are not affected.
  struct Completed {
    std::shared_ptr<const SparseStack> stack;  // null for a run of stacks without events
    int64_t first_index = 0, last_index = 0;   // the run's stacks (first = last for a stack)
    int64_t start_t_us = 0, end_t_us = 0;
  };
  struct Fed {
    std::vector<Completed> completed;
    int64_t dropped = 0;
    int64_t over_budget = 0;
    absl::Status budget;
    const char* budget_key = nullptr;  // the refusing budget's config key (StackMemoryLedger)
    int64_t late_events = 0;
    int64_t chunk_events = 0;  // CD events the chunk carried
  };
  static constexpr int kMaxStacksPerChunk = 32;
  // Memory a stream keeps between chunks besides its stacker: the packed events' buffer (given
  // back past this many events) and a RAW header awaiting its first line.
  static constexpr size_t kKeptPackedEvents = 1 << 15;
  static constexpr size_t kMaxHeaderWait = 64 << 10;
  // What a stream reserves against the frame budgets: its stacker's worst case and the above.
  static int64_t ReservedBytes(const events::StackOptions& options);
  absl::StatusOr<Fed> Feed(const v1::EventChunk& chunk);

  const pipeline::PoseModel& model() const { return served_->model(); }
  const std::shared_ptr<pipeline::SPoseExecutorPool>& served() const { return served_; }

 private:
  EventStream() = default;
  void OnStack(const events::EventStack& stack);
  void OnQuiet(const events::QuietStacks& run);

  std::shared_ptr<pipeline::SPoseExecutorPool> served_;
  std::shared_ptr<StackMemoryLedger> ledger_;
  StackMemoryLedger::StreamTotal held_;
  std::string client_;
  std::unique_ptr<events::EventDecoder> decoder_;  // RAW input, from the first RAW chunk
  std::unique_ptr<events::EventStacker> stacker_;
  std::unique_ptr<StackMemoryLedger::Charge> frames_charge_;  // the stacker's worst case
  Fed completed_;
  int copies_ = 0;
  std::vector<events::CdEvent> packed_;
  std::string header_;  // RAW bytes held until the header's first line is whole
  absl::Status failed_;
};

// The front stage of an event stack's job: SPose on the pool's kind of backend (loihi2's
// executor on the loihi2 pool, cpu's on the others, lent by the model's executor pool), then
// the landmarks' PnP problem. The SPose output is kept in `output` for the result.
struct StackJobState {
  std::shared_ptr<pipeline::SPoseExecutorPool> served;
  std::shared_ptr<const SparseStack> stack;
  pipeline::StackPoseOptions options;
  // Filled by the front stage.
  spose::SPoseOutput output;
  std::vector<int> used;
  std::string spose_backend;
  double spose_ms = 0;
  cost::Energy spose_energy;
};
backends::FrontStage MakeSPoseFrontStage(std::shared_ptr<StackJobState> state,
                                         double cpu_power_per_core_w);

// Adds SPose's figures to a stack job's result (after FillResult, whose inliers the caller has
// mapped to the model's landmarks with pipeline::InliersToLandmarks; the stack's own fields are
// set when it is read).
void FillStackResult(const StackJobState& state, v1::PoseResult& out);

}  // namespace neuropose::server
