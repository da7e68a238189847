// Seeds derived by hashing, so that every (stream, index, ...) gets an independent generator
// whatever the order or thread it runs in.
#pragma once

#include <cstdint>
#include <initializer_list>

namespace neuropose::eval {

// SplitMix64's finalizer (Steele, Lea and Flood 2014).
inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// The seed for `parts` (a stream id, then indices) under a run's `seed`.
inline uint64_t HashSeed(uint64_t seed, std::initializer_list<uint64_t> parts) {
  uint64_t h = SplitMix64(seed);
  for (const uint64_t v : parts) h = SplitMix64(h ^ SplitMix64(v));
  return h;
}

}  // namespace neuropose::eval
