// Giving freed memory back to the system, so that a long-running daemon's RSS follows what it
// holds rather than the most it ever held. glibc's malloc (Debian 12: 2.36) keeps freed memory
// in its arenas, one per thread up to 8 per core, and trims only the top of each, past its trim
// threshold. And each time a mapped block is freed, it raises its mmap threshold to that block's
// size (up to 32 MiB) and the trim threshold to twice that (mallopt(3)), so that later buffers of
// that size (gRPC messages, stack copies) come from the arenas and stay there once freed. Both
// made the soak's RSS creep (docs/results.md, "Soak and chaos"). Event frames are mapped by
// their own code (events/zeroed_floats.h) and are not concerned.
#pragma once

#include <thread>

#include "absl/time/time.h"
#include "base/mutex.h"

namespace neuropose::server {

// Keeps glibc's mmap and trim thresholds where glibc starts them (128 KiB each), so that they no
// longer rise: a block of at least kMappedBlockBytes is mapped unless an arena holds a free chunk
// that fits, and unmapped when freed. Process-wide and idempotent; to be called before the
// daemon allocates much (a threshold already raised is reset, but what it let into the arenas
// stays there). A no-op without glibc's allocator (the sanitizers bring their own).
inline constexpr size_t kMappedBlockBytes = size_t{128} << 10;
void MapLargeBlocks();

// Returns the arenas' free pages to the system (glibc's malloc_trim(0): the top of every arena
// and every whole free page inside them). True when the allocator reports it released memory.
bool ReleaseFreeMemory();

// A thread that calls ReleaseFreeMemory every `interval`. malloc_trim locks one arena at a time,
// so an allocating thread waits at most for the walk of its own arena.
class PeriodicMemoryRelease {
 public:
  explicit PeriodicMemoryRelease(absl::Duration interval);  // interval > 0
  // Stops and joins the thread (within one wake-up, not one interval).
  ~PeriodicMemoryRelease();
  PeriodicMemoryRelease(const PeriodicMemoryRelease&) = delete;
  PeriodicMemoryRelease& operator=(const PeriodicMemoryRelease&) = delete;

  // Calls of ReleaseFreeMemory so far (whether or not there was anything to give back).
  int runs() const;

 private:
  void Loop(absl::Duration interval);

  mutable base::Mutex mu_;
  base::CondVar wake_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  int runs_ ABSL_GUARDED_BY(mu_) = 0;
  std::thread thread_;
};

}  // namespace neuropose::server
