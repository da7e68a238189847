// Giving freed memory back to the system, so that a long-running daemon's RSS follows what it
// holds rather than the most it ever held. glibc's malloc (Debian 12: 2.36) keeps freed memory
// in its arenas, one per thread up to 8 per core, and trims only the top of each, past its trim
// threshold. And each time a mapped block is freed, it raises its mmap threshold to that block's
// size (up to 32 MiB) and the trim threshold to twice that (mallopt(3)), so that later buffers of
// that size (gRPC messages, stack copies) come from the arenas and stay there once freed. Both
// made the soak's RSS creep (docs/results.md, "Soak and chaos"). Event frames are mapped by
// their own code (events/zeroed_floats.h) and are not concerned.
#pragma once

#include <cstddef>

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

}  // namespace neuropose::server
