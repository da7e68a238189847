// Giving freed memory back to the system, so that a long-running daemon's RSS follows what it
// holds rather than the most it ever held. glibc's malloc (Debian 12: 2.36) keeps freed memory
// in its arenas, one per thread up to 8 per core, and only trims the top of each; and after a
// large mapped block is freed it raises its mmap threshold to that block's size (up to 32 MiB,
// mallopt(3)), so that later buffers of that size (event frames, gRPC messages) come from the
// arenas and fragment them. Both made the soak's RSS creep (docs/results.md, "Soak and chaos").
#pragma once

#include <thread>

#include "absl/time/time.h"
#include "base/mutex.h"

namespace neuropose::server {

// Fixes glibc's mmap threshold at kMappedBlockBytes: blocks at least that large are always
// mapped, and unmapped when freed. Fixing it also stops the dynamic adjustment of the trim
// threshold (mallopt(3)). Process-wide and idempotent; a no-op without glibc's allocator (the
// sanitizers bring their own).
inline constexpr size_t kMappedBlockBytes = size_t{1} << 20;
void MapLargeBlocks();

// Returns the arenas' free pages to the system (glibc's malloc_trim(0): the top of every arena
// and every whole free page inside them). True when the allocator reports it released memory.
bool ReleaseFreeMemory();

// A thread that calls ReleaseFreeMemory every `interval`. malloc_trim locks one arena at a time,
// so allocating threads wait at most for one arena's walk (well under a millisecond for the
// daemon's tens of MiB).
class PeriodicMemoryRelease {
 public:
  explicit PeriodicMemoryRelease(absl::Duration interval);  // interval > 0
  // Stops and joins the thread (within one wake-up, not one interval).
  ~PeriodicMemoryRelease();
  PeriodicMemoryRelease(const PeriodicMemoryRelease&) = delete;
  PeriodicMemoryRelease& operator=(const PeriodicMemoryRelease&) = delete;

  // Releases done so far.
  int releases() const;

 private:
  void Loop(absl::Duration interval);

  mutable base::Mutex mu_;
  base::CondVar wake_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  int releases_ ABSL_GUARDED_BY(mu_) = 0;
  std::thread thread_;
};

}  // namespace neuropose::server
