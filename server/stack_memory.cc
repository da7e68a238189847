#include "server/stack_memory.h"

#include <algorithm>

#include "absl/strings/str_format.h"

namespace neuropose::server {
namespace {

double MiB(int64_t bytes) { return static_cast<double>(bytes) / (1 << 20); }

}  // namespace

std::shared_ptr<StackMemoryLedger> StackMemoryLedger::ForStacks(int64_t per_stream_bytes,
                                                                int64_t per_client_bytes,
                                                                int64_t total_bytes) {
  return std::shared_ptr<StackMemoryLedger>(new StackMemoryLedger(
      "event stacks waiting for a backend", "send events no faster than they are solved",
      {per_stream_bytes, kStreamBudget}, {per_client_bytes, kClientBudget},
      {total_bytes, kTotalBudget}));
}

std::shared_ptr<StackMemoryLedger> StackMemoryLedger::ForFrames(int64_t per_client_bytes,
                                                                int64_t total_bytes) {
  return std::shared_ptr<StackMemoryLedger>(new StackMemoryLedger(
      "frame buffers of open event streams", "", {}, {per_client_bytes, kFrameClientBudget},
      {total_bytes, kFrameTotalBudget}));
}

StackMemoryLedger::Charge::~Charge() {
  if (ledger_) ledger_->Return(client_, stream_.get(), bytes_);
}

absl::StatusOr<std::unique_ptr<StackMemoryLedger::Charge>> StackMemoryLedger::Take(
    const std::string& client, const StreamTotal& stream, int64_t bytes, const char** refused_by) {
  base::MutexLock lock(&mu_);
  const auto refuse = [&](const Budget& budget, std::string message) {
    if (refused_by != nullptr) *refused_by = budget.key;
    return absl::ResourceExhaustedError(std::move(message));
  };
  if (per_stream_.bytes > 0 && *stream + bytes > per_stream_.bytes) {
    return refuse(per_stream_,
                  absl::StrFormat("this stream holds %.1f MiB of %s; %.1f MiB more would pass its "
                                  "budget of %.1f MiB (streams.%s)%s%s",
                                  MiB(*stream), holds_, MiB(bytes), MiB(per_stream_.bytes),
                                  per_stream_.key, *advice_ != '\0' ? ": " : "", advice_));
  }
  const auto held = clients_.find(client);
  const int64_t client_held = held == clients_.end() ? 0 : held->second;
  if (per_client_.bytes > 0 && client_held + bytes > per_client_.bytes) {
    return refuse(per_client_,
                  absl::StrFormat("client '%s' holds %.1f MiB of %s over all its "
                                  "streams; %.1f MiB more would pass its budget of "
                                  "%.1f MiB (streams.%s)",
                                  client.substr(0, 64), MiB(client_held), holds_, MiB(bytes),
                                  MiB(per_client_.bytes), per_client_.key));
  }
  if (total_budget_.bytes > 0 && total_ + bytes > total_budget_.bytes) {
    return refuse(total_budget_,
                  absl::StrFormat("the daemon holds %.1f MiB of %s over all clients; %.1f MiB "
                                  "more would pass its budget of %.1f MiB (streams.%s)",
                                  MiB(total_), holds_, MiB(bytes), MiB(total_budget_.bytes),
                                  total_budget_.key));
  }
  clients_[client] += bytes;
  *stream += bytes;
  total_ += bytes;
  return std::unique_ptr<Charge>(new Charge(shared_from_this(), client, stream, bytes));
}

void StackMemoryLedger::Return(const std::string& client, int64_t* stream, int64_t bytes) {
  base::MutexLock lock(&mu_);
  *stream -= bytes;
  total_ -= bytes;
  auto it = clients_.find(client);
  if (it != clients_.end() && (it->second -= bytes) <= 0) clients_.erase(it);
}

int64_t StackMemoryLedger::total_bytes() const {
  base::MutexLock lock(&mu_);
  return total_;
}

int64_t StackMemoryLedger::client_bytes(const std::string& client) const {
  base::MutexLock lock(&mu_);
  auto it = clients_.find(client);
  return it == clients_.end() ? 0 : it->second;
}

SparseStack::SparseStack(const events::EventStack& stack)
    : info_(stack), frame_events_(stack.frame_events.begin(), stack.frame_events.end()) {
  info_.data = {};
  info_.frame_cells = {};
  info_.frame_events = frame_events_;
  size_t cells = 0;
  for (const std::vector<uint32_t>& frame : stack.frame_cells) cells += frame.size();
  cells_.reserve(cells);
  counts_.reserve(cells);
  for (int j = 0; j < stack.frames; ++j) {
    const size_t offset = static_cast<size_t>(j) * stack.frame_size();
    const std::span<const float> frame = stack.frame(j);
    for (const uint32_t cell : stack.frame_cells[static_cast<size_t>(j)]) {
      // The stacker's buffer is at most kMaxStackerBytes: every index fits in 32 bits.
      cells_.push_back(static_cast<uint32_t>(offset + cell));
      counts_.push_back(frame[cell]);
    }
  }
}

events::EventStack SparseStack::Dense(events::ZeroedFloats& buffer) const {
  const size_t size = static_cast<size_t>(info_.frames) * info_.frame_size();
  if (buffer.size() != size) buffer = events::ZeroedFloats(size);
  for (size_t i = 0; i < cells_.size(); ++i) buffer[cells_[i]] = counts_[i];
  events::EventStack dense = info_;
  dense.data = buffer.span();
  return dense;
}

void SparseStack::Clear(events::ZeroedFloats& buffer) const {
  if (buffer.size() != static_cast<size_t>(info_.frames) * info_.frame_size()) return;
  for (const uint32_t cell : cells_) buffer[cell] = 0.0f;
}

int64_t SparseStack::bytes() const {
  return static_cast<int64_t>(sizeof(*this) + frame_events_.capacity() * sizeof(int64_t) +
                              cells_.capacity() * sizeof(uint32_t) +
                              counts_.capacity() * sizeof(float));
}

}  // namespace neuropose::server
