// Event stacks a daemon holds for queued jobs: a sparse copy per stack (its nonzero cells, so
// memory follows the events, not the sensor), made dense only on the worker that runs it, and
// the ledger that keeps what each stream and each client holds within the configured budgets.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include "base/mutex.h"
#include "events/event_stack.h"

namespace neuropose::server {

// Bytes held per stream, per client and in all, each against its budget (a budget of 0 is
// none). A daemon keeps two: the sparse copies of event stacks waiting for a backend (taken by a
// stream as it copies a stack, returned when the last reference to the copy goes, its job done
// or withdrawn, whichever thread that is on), and each open event stream's frame buffer at its
// worst case (taken when the stream's first chunk names its model, returned when the stream
// ends). Thread-safe.
class StackMemoryLedger : public std::enable_shared_from_this<StackMemoryLedger> {
 public:
  // A stream's running total; shared with the charges it took, which may outlive the stream.
  using StreamTotal = std::shared_ptr<int64_t>;

  // Returns the bytes to the ledger when destroyed.
  class Charge {
   public:
    Charge(const Charge&) = delete;
    Charge& operator=(const Charge&) = delete;
    ~Charge();
    int64_t bytes() const { return bytes_; }

   private:
    friend class StackMemoryLedger;
    Charge(std::shared_ptr<StackMemoryLedger> ledger, std::string client, StreamTotal stream,
           int64_t bytes)
        : ledger_(std::move(ledger)),
          client_(std::move(client)),
          stream_(std::move(stream)),
          bytes_(bytes) {}
    std::shared_ptr<StackMemoryLedger> ledger_;
    std::string client_;
    StreamTotal stream_;
    int64_t bytes_;
  };

  // The config keys of the budgets (under "streams").
  static constexpr char kStreamBudget[] = "max_stack_mib_per_stream";
  static constexpr char kClientBudget[] = "max_stack_mib_per_client";
  static constexpr char kTotalBudget[] = "max_stack_mib";
  static constexpr char kFrameClientBudget[] = "max_frame_mib_per_client";
  static constexpr char kFrameTotalBudget[] = "max_frame_mib";

  // Stacks waiting for a backend, within a budget per stream, one per client and one for all
  // clients.
  static std::shared_ptr<StackMemoryLedger> ForStacks(int64_t per_stream_bytes,
                                                      int64_t per_client_bytes,
                                                      int64_t total_bytes);
  // Open event streams' frame buffers, within a budget per client and one for all clients.
  static std::shared_ptr<StackMemoryLedger> ForFrames(int64_t per_client_bytes,
                                                      int64_t total_bytes);

  StreamTotal NewStream() { return std::make_shared<int64_t>(0); }

  // RESOURCE_EXHAUSTED naming the budget when `bytes` more would pass the stream's, the
  // client's or the total one; `refused_by`, when given, is then set to that budget's key.
  absl::StatusOr<std::unique_ptr<Charge>> Take(const std::string& client, const StreamTotal& stream,
                                               int64_t bytes, const char** refused_by = nullptr);

  int64_t total_bytes() const;
  int64_t client_bytes(const std::string& client) const;

 private:
  struct Budget {
    int64_t bytes = 0;  // 0: none
    const char* key = nullptr;
  };
  // What the ledger holds, as its refusals say it ("event stacks waiting for a backend"), and
  // the advice a stream's refusal adds.
  StackMemoryLedger(const char* holds, const char* advice, Budget per_stream, Budget per_client,
                    Budget total)
      : holds_(holds),
        advice_(advice),
        per_stream_(per_stream),
        per_client_(per_client),
        total_budget_(total) {}
  void Return(const std::string& client, int64_t* stream, int64_t bytes);

  const char* const holds_;
  const char* const advice_;
  const Budget per_stream_;
  const Budget per_client_;
  const Budget total_budget_;
  mutable base::Mutex mu_;
  int64_t total_ ABSL_GUARDED_BY(mu_) = 0;
  std::unordered_map<std::string, int64_t> clients_ ABSL_GUARDED_BY(mu_);  // clients holding bytes
};

// The two ledgers of a daemon's event input (see StackMemoryLedger).
struct EventMemory {
  std::shared_ptr<StackMemoryLedger> stacks;
  std::shared_ptr<StackMemoryLedger> frames;
};

// A completed stack kept for its job: its times and sizes, and per frame its nonzero cells with
// their counts. Copying one costs time and memory linear in its events.
class SparseStack {
 public:
  // `stack` as an EventStacker hands it over: with its frames' nonzero cells listed.
  explicit SparseStack(const events::EventStack& stack);

  // Index, times, sizes and event counts; `data` and `frame_cells` are empty.
  const events::EventStack& info() const { return info_; }
  // The dense [J][2][H][W] stack, in `buffer`, viewed by the returned stack. A buffer of the
  // right size must be all zeros (as Clear leaves it); any other is replaced by a zeroed one
  // (whose untouched pages take no memory).
  events::EventStack Dense(events::ZeroedFloats& buffer) const;
  // Zeroes the cells Dense set, so that `buffer` can be reused without a memset of the whole
  // stack (tens of MB for a large sensor).
  void Clear(events::ZeroedFloats& buffer) const;
  // What this copy holds in memory.
  int64_t bytes() const;

  std::unique_ptr<StackMemoryLedger::Charge> charge;  // its share of the budgets, if taken

 private:
  events::EventStack info_;
  std::vector<int64_t> frame_events_;
  std::vector<uint32_t> cells_;  // index into the whole [J][2][H][W] stack
  std::vector<float> counts_;
};

}  // namespace neuropose::server
