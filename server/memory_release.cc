#include "server/memory_release.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "absl/time/clock.h"
#include "base/thread_name.h"

namespace neuropose::server {

void MapLargeBlocks() {
#if defined(__GLIBC__)
  // Setting either turns off the dynamic adjustment of both; each is set, so that neither keeps a
  // value that startup's frees raised.
  mallopt(M_MMAP_THRESHOLD, static_cast<int>(kMappedBlockBytes));
  mallopt(M_TRIM_THRESHOLD, static_cast<int>(kMappedBlockBytes));
#endif
}

bool ReleaseFreeMemory() {
#if defined(__GLIBC__)
  return malloc_trim(0) == 1;
#else
  return false;
#endif
}

PeriodicMemoryRelease::PeriodicMemoryRelease(absl::Duration interval)
    : thread_([this, interval] { Loop(interval); }) {}

PeriodicMemoryRelease::~PeriodicMemoryRelease() {
  {
    base::MutexLock lock(&mu_);
    stopping_ = true;
  }
  wake_.SignalAll();
  thread_.join();
}

int PeriodicMemoryRelease::runs() const {
  base::MutexLock lock(&mu_);
  return runs_;
}

void PeriodicMemoryRelease::Loop(absl::Duration interval) {
  base::NameThisThread("np-mem-release");
  for (;;) {
    {
      base::MutexLock lock(&mu_);
      const absl::Time next = absl::Now() + interval;
      while (!stopping_ && absl::Now() < next) wake_.WaitWithDeadline(&mu_, next);
      if (stopping_) return;
    }
    ReleaseFreeMemory();
    base::MutexLock lock(&mu_);
    ++runs_;
  }
}

}  // namespace neuropose::server
