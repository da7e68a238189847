// The daemon's memory release (server/memory_release.h): what glibc keeps after a free goes back
// to the system, large blocks stay mapped, and the periodic release (base/periodic_thread.h) runs
// and stops on time.
#include "server/memory_release.h"

#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <unistd.h>

#include "absl/time/clock.h"
#include "base/periodic_thread.h"

namespace neuropose::server {
namespace {

// The sanitizers replace malloc: glibc's arenas are not what the program allocates from.
#if !defined(__GLIBC__) || defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kGlibcMalloc = false;
#elif defined(__has_feature)
constexpr bool kGlibcMalloc = !__has_feature(address_sanitizer) && !__has_feature(thread_sanitizer);
#else
constexpr bool kGlibcMalloc = true;
#endif

// Resident bytes of this process (/proc/self/statm's second field, in pages).
long ResidentBytes() {
  std::ifstream statm("/proc/self/statm");
  long size = 0, resident = 0;
  statm >> size >> resident;
  return resident * sysconf(_SC_PAGESIZE);
}

TEST(MemoryReleaseTest, FreedBlocksInsideAnArenaGoBackToTheSystem) {
  if (!kGlibcMalloc) GTEST_SKIP() << "needs glibc's malloc (not a sanitizer's)";
  // 64 MiB of 16 KiB blocks, all freed but one block in 32: the kept ones pin the arena's top,
  // so that free() alone cannot trim it, as a daemon's long-lived objects do.
  constexpr int kBlocks = 4096;
  constexpr size_t kBlockBytes = 16 << 10;
  std::vector<char*> kept;
  std::thread allocator([&] {  // a thread of its own gets an arena of its own
    std::vector<char*> blocks(kBlocks);
    for (char*& block : blocks) {
      block = static_cast<char*>(std::malloc(kBlockBytes));
      for (size_t i = 0; i < kBlockBytes; i += 4096) block[i] = 1;  // make it resident
    }
    for (int i = 0; i < kBlocks; ++i) {
      if (i % 32 == 31) {
        kept.push_back(blocks[i]);
      } else {
        std::free(blocks[i]);
      }
    }
  });
  allocator.join();
  const long before = ResidentBytes();
  EXPECT_TRUE(ReleaseFreeMemory());
  const long after = ResidentBytes();
  EXPECT_GT(before - after, 32L << 20) << "before " << before << " B, after " << after << " B";
  for (char* block : kept) std::free(block);
}

// malloc that the optimizer cannot pair with its free and drop.
void* Allocate(size_t bytes) {
  void* block = std::malloc(bytes);
  asm volatile("" : : "g"(block) : "memory");
  return block;
}

TEST(MemoryReleaseTest, LargeBlocksStayMappedAfterALargerOneIsFreed) {
  if (!kGlibcMalloc) GTEST_SKIP() << "needs glibc's malloc (not a sanitizer's)";
#if defined(__GLIBC__)
  MapLargeBlocks();
  // Without a fixed threshold, freeing the 8 MiB block would raise it to 8 MiB, and the 4 MiB
  // block after it would come from an arena.
  std::free(Allocate(8 << 20));
  const size_t mapped_before = mallinfo2().hblks;
  void* block = Allocate(4 << 20);
  EXPECT_EQ(mallinfo2().hblks, mapped_before + 1) << "the 4 MiB block is not mapped";
  std::free(block);
  void* small = Allocate(kMappedBlockBytes / 2);
  EXPECT_EQ(mallinfo2().hblks, mapped_before) << "a block under the threshold is mapped";
  std::free(small);
#endif
}

TEST(MemoryReleaseTest, ReleasesAtItsIntervalAndStopsWithinAWakeUp) {
  {
    base::PeriodicThread release("np-mem-release", absl::Milliseconds(10),
                                 [] { ReleaseFreeMemory(); });
    const absl::Time give_up = absl::Now() + absl::Seconds(10);
    while (release.runs() < 3 && absl::Now() < give_up) absl::SleepFor(absl::Milliseconds(5));
    EXPECT_GE(release.runs(), 3);
  }
  const absl::Time start = absl::Now();
  {
    base::PeriodicThread release("np-mem-release", absl::Hours(1), [] { ReleaseFreeMemory(); });
  }
  EXPECT_LT(absl::Now() - start, absl::Seconds(5)) << "the destructor waited for the interval";
}

}  // namespace
}  // namespace neuropose::server
