// What the event-reader fuzzers check, for any input: the reader decodes the input whole, in
// pieces split at positions derived from the input's first bytes (and, for small inputs, one
// byte at a time), and the invariants below must hold; a broken one prints what broke and
// aborts, which libFuzzer (or the CTest replay, fuzz/replay_main.cc) reports as a crash.
//   - every split gives the same status, events, triggers (and their interleaving), sensor,
//     and, when the decode succeeds or ends in DATA_LOSS, the same stats;
//   - after an error every later Feed and Finish returns that error;
//   - every event lies inside the sensor the decoder reports (else the format's range), with
//     polarity 0 or 1; triggers fit the format;
//   - stats add up: events (and on_events, triggers) match what the sink received, first and
//     last times match, no counter is negative, every byte and word is accounted for;
//   - RAW formats: times never go back by more than the format's TIME_HIGH step allows;
//   - encoding the decoded stream and decoding it again gives the same events.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "events/event.h"
#include "events/event_decoder.h"

// The fuzzer's entry point: LLVMFuzzerTestOneInput for libFuzzer; a function named `name`
// when the sources are built into the replay test (NEUROPOSE_FUZZ_REPLAY).
#ifdef NEUROPOSE_FUZZ_REPLAY
#define NEUROPOSE_FUZZ_TARGET(name) int name(const uint8_t* data, size_t size)
#else
#define NEUROPOSE_FUZZ_TARGET(name) \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
#endif

namespace neuropose::fuzz {

// Prints "fuzz invariant broken" with the place and the details, then aborts.
[[noreturn]] void Fail(const char* file, int line, const char* condition, const std::string& what);

#define NEUROPOSE_FUZZ_CHECK(condition, what)                                        \
  do {                                                                               \
    if (!(condition)) ::neuropose::fuzz::Fail(__FILE__, __LINE__, #condition, what); \
  } while (0)

// Everything a sink received, in stream order.
class RecordingSink : public events::EventSink {
 public:
  void OnEvents(std::span<const events::CdEvent> batch) override;
  void OnTriggers(std::span<const events::TriggerEvent> batch) override;

  std::vector<events::CdEvent> events;
  std::vector<events::TriggerEvent> triggers;
  std::vector<size_t> trigger_at;  // events.size() when each trigger arrived
  int64_t batch_event_sum = 0;     // sum of the OnEvents batch sizes
};

// One decode of one input.
struct Decoded {
  absl::Status status;
  events::DecodeStats stats;
  events::SensorSize sensor;
  RecordingSink sink;
};

// What a reader's fuzzer knows about its format.
struct ReaderRules {
  events::EventFormat format;
  size_t word_bytes = 0;          // RAW: bytes a word; 0 for CSV
  uint32_t coordinate_range = 0;  // x and y are below this when the sensor is unknown
  int64_t max_time_back = -1;     // how far a time may go back in the stream; -1: no order
  // RAW: how far one TIME_HIGH step back short of a wrap (stats.time_steps_back) can take time
  // back: half of TIME_HIGH's range. Each such step adds this much to max_time_back.
  int64_t time_step_back_us = 0;
  int max_trigger_id = 0;
  // The decoder options for an input (derived from its first bytes).
  events::DecoderOptions (*options)(std::span<const uint8_t> input) = nullptr;
  // The format's own stats rules.
  void (*check_stats)(const Decoded& decoded, std::span<const uint8_t> input) = nullptr;
  // Formats the decoded stream is re-encoded into; the reader's own format carries triggers.
  std::vector<events::EventFormat> round_trips;
};

// Runs every check on one input; returns 0 (libFuzzer's convention) or aborts.
int CheckReader(const ReaderRules& rules, const uint8_t* data, size_t size);

}  // namespace neuropose::fuzz
