// libFuzzer target for the Prophesee RAW EVT 2.0 reader (events/evt2_decoder.h); the checks
// are in fuzz/fuzz_checks.h.
#include <cstddef>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "fuzz/fuzz_checks.h"
#include "fuzz/raw_rules.h"

namespace neuropose::fuzz {
namespace {

using events::SkipReason;

// Each CD word (0x0, 0x1) gives one event or one skip, and so does each EXT_TRIGGER (0xA);
// OTHERS and CONTINUED are not interpreted, the other types are reserved.
void CheckEvt2Stats(const Decoded& d, std::span<const uint8_t> /*input*/) {
  const events::DecodeStats& s = d.stats;
  const std::string what = absl::StrCat("EVT 2.0 stats: ", s.events, " events, ", s.triggers,
                                        " triggers, ", s.skipped_total(), " skipped");
  NEUROPOSE_FUZZ_CHECK(WordsOf(d, 0x0, 0x1, 0xA) == s.events + s.triggers +
                                                        SkippedFor(d, SkipReason::kOutsideSensor) +
                                                        SkippedFor(d, SkipReason::kEventBeforeTime),
                       what);
  NEUROPOSE_FUZZ_CHECK(s.on_events <= WordsOf(d, 0x1), what);
  NEUROPOSE_FUZZ_CHECK(SkippedFor(d, SkipReason::kNotInterpreted) == WordsOf(d, 0xE, 0xF), what);
  NEUROPOSE_FUZZ_CHECK(SkippedFor(d, SkipReason::kReservedType) ==
                           WordsOf(d, 0x2, 0x3, 0x4, 0x5, 0x6, 0x7, 0x9, 0xB, 0xC, 0xD),
                       what);
  NEUROPOSE_FUZZ_CHECK(SkippedFor(d, SkipReason::kVectorWithoutBase) == 0 &&
                           SkippedFor(d, SkipReason::kEventWithoutRow) == 0 && s.lines == 0,
                       what);
  NEUROPOSE_FUZZ_CHECK(s.time_wraps <= WordsOf(d, 0x8), what);
}

}  // namespace
}  // namespace neuropose::fuzz

NEUROPOSE_FUZZ_TARGET(FuzzEvt2) {
  using neuropose::events::EventFormat;
  static const neuropose::fuzz::ReaderRules rules{
      .format = EventFormat::kEvt2,
      .word_bytes = 4,
      .coordinate_range = 2048,
      // A CD event's 6 time bits may go back within one TIME_HIGH (64 µs).
      .max_time_back = 63,
      // A TIME_HIGH step back short of a wrap: at most half of 2^28 steps of 64 µs.
      .time_step_back_us = int64_t{1} << 33,
      .max_trigger_id = 31,
      .options = neuropose::fuzz::RawOptions,
      .check_stats = neuropose::fuzz::CheckEvt2Stats,
      // Any EVT 2.0 stream's events fit EVT 3.0 too (its TIME_HIGH step is 4096 µs).
      .round_trips = {EventFormat::kEvt2, EventFormat::kEvt3, EventFormat::kCsv},
  };
  return neuropose::fuzz::CheckReader(rules, data, size);
}
