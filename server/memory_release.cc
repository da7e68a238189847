#include "server/memory_release.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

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

}  // namespace neuropose::server
