// What the two RAW fuzzers share: the decoder options derived from an input, and the stats
// rules of a RAW word stream.
#pragma once

#include <cstdint>
#include <span>

#include "events/event_decoder.h"
#include "fuzz/fuzz_checks.h"

namespace neuropose::fuzz {

// An input starting with '%' (or empty) is a file, header first; any other is a bare word
// stream (a live camera's), and then when its first byte is odd the next two give a sensor
// size from the options (1 to 2296 pixels, so also larger than the format's 2048).
inline events::DecoderOptions RawOptions(std::span<const uint8_t> input) {
  events::DecoderOptions options;
  options.expect_header = input.empty() || input[0] == '%';
  if (!options.expect_header && input.size() >= 3 && (input[0] & 1) != 0) {
    options.sensor = {1 + 9 * input[1], 1 + 9 * input[2]};
  }
  return options;
}

inline int64_t SkippedFor(const Decoded& d, events::SkipReason reason) {
  return d.stats.skipped_for(reason);
}

// Sum of the word counts of the given types.
template <typename... Types>
int64_t WordsOf(const Decoded& d, Types... types) {
  return (d.stats.word_types[types] + ...);
}

}  // namespace neuropose::fuzz
