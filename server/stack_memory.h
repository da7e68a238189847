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

// Bytes held, per client and in all, against two budgets. Charges are taken by a stream as it
// copies a stack and returned when the last reference to the copy goes (its job done or
// withdrawn), whichever thread that is on. Thread-safe.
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

  static std::shared_ptr<StackMemoryLedger> Create(int64_t per_stream_bytes,
                                                   int64_t per_client_bytes);

  StreamTotal NewStream() { return std::make_shared<int64_t>(0); }
  // The config keys of the two budgets.
  static constexpr char kStreamBudget[] = "max_stack_mib_per_stream";
  static constexpr char kClientBudget[] = "max_stack_mib_per_client";

  // RESOURCE_EXHAUSTED naming the budget when `bytes` more would pass the stream's or the
  // client's; `refused_by`, when given, is then set to that budget's key.
  absl::StatusOr<std::unique_ptr<Charge>> Take(const std::string& client, const StreamTotal& stream,
                                               int64_t bytes, const char** refused_by = nullptr);

  int64_t total_bytes() const;
  int64_t client_bytes(const std::string& client) const;
  int64_t per_stream_bytes() const { return per_stream_; }
  int64_t per_client_bytes() const { return per_client_; }

 private:
  StackMemoryLedger(int64_t per_stream, int64_t per_client)
      : per_stream_(per_stream), per_client_(per_client) {}
  void Return(const std::string& client, int64_t* stream, int64_t bytes);

  const int64_t per_stream_;
  const int64_t per_client_;
  mutable base::Mutex mu_;
  int64_t total_ ABSL_GUARDED_BY(mu_) = 0;
  std::unordered_map<std::string, int64_t> clients_ ABSL_GUARDED_BY(mu_);  // clients holding bytes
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
