#include "server/stack_memory.h"

#include <algorithm>

#include "absl/strings/str_format.h"

namespace neuropose::server {
namespace {

double MiB(int64_t bytes) { return static_cast<double>(bytes) / (1 << 20); }

}  // namespace

std::shared_ptr<StackMemoryLedger> StackMemoryLedger::Create(int64_t per_stream_bytes,
                                                             int64_t per_client_bytes) {
  return std::shared_ptr<StackMemoryLedger>(
      new StackMemoryLedger(per_stream_bytes, per_client_bytes));
}

StackMemoryLedger::Charge::~Charge() {
  if (ledger_) ledger_->Return(client_, stream_.get(), bytes_);
}

absl::StatusOr<std::unique_ptr<StackMemoryLedger::Charge>> StackMemoryLedger::Take(
    const std::string& client, const StreamTotal& stream, int64_t bytes, const char** refused_by) {
  base::MutexLock lock(&mu_);
  if (*stream + bytes > per_stream_) {
    if (refused_by != nullptr) *refused_by = kStreamBudget;
    return absl::ResourceExhaustedError(absl::StrFormat(
        "this stream holds %.1f MiB of event stacks waiting for a backend; %.1f MiB more would "
        "pass its budget of %.1f MiB (streams.%s): send events no faster than they are solved",
        MiB(*stream), MiB(bytes), MiB(per_stream_), kStreamBudget));
  }
  int64_t& held = clients_[client];
  if (held + bytes > per_client_) {
    if (held == 0) clients_.erase(client);
    if (refused_by != nullptr) *refused_by = kClientBudget;
    return absl::ResourceExhaustedError(absl::StrFormat(
        "client '%s' holds %.1f MiB of event stacks waiting for a backend over all its streams; "
        "%.1f MiB more would pass its budget of %.1f MiB (streams.%s)",
        client.substr(0, 64), MiB(held), MiB(bytes), MiB(per_client_), kClientBudget));
  }
  held += bytes;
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
