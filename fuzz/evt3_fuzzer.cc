// libFuzzer target for the Prophesee RAW EVT 3.0 reader (events/evt3_decoder.h); the checks
// are in fuzz/fuzz_checks.h.
#include <cstddef>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "fuzz/fuzz_checks.h"
#include "fuzz/raw_rules.h"

namespace neuropose::fuzz {
namespace {

using events::SkipReason;

// Each EVT_ADDR_X (0x2) and EXT_TRIGGER (0xA) word gives one event or one skip; a vector
// (VECT_12 0x4, VECT_8 0x5) up to 12 or 8. CONTINUED_4, OTHERS and CONTINUED_12 are not
// interpreted; 0x1, 0x9, 0xB, 0xC, 0xD are reserved.
void CheckEvt3Stats(const Decoded& d, std::span<const uint8_t> /*input*/) {
  const events::DecodeStats& s = d.stats;
  const std::string what = absl::StrCat("EVT 3.0 stats: ", s.events, " events, ", s.triggers,
                                        " triggers, ", s.skipped_total(), " skipped");
  const int64_t given = s.events + s.triggers + SkippedFor(d, SkipReason::kOutsideSensor) +
                        SkippedFor(d, SkipReason::kEventBeforeTime) +
                        SkippedFor(d, SkipReason::kEventWithoutRow) +
                        SkippedFor(d, SkipReason::kVectorWithoutBase);
  const int64_t single = WordsOf(d, 0x2, 0xA);
  NEUROPOSE_FUZZ_CHECK(given >= single, what);
  NEUROPOSE_FUZZ_CHECK(given <= single + 12 * WordsOf(d, 0x4) + 8 * WordsOf(d, 0x5), what);
  NEUROPOSE_FUZZ_CHECK(SkippedFor(d, SkipReason::kNotInterpreted) == WordsOf(d, 0x7, 0xE, 0xF),
                       what);
  NEUROPOSE_FUZZ_CHECK(
      SkippedFor(d, SkipReason::kReservedType) == WordsOf(d, 0x1, 0x9, 0xB, 0xC, 0xD), what);
  NEUROPOSE_FUZZ_CHECK(
      SkippedFor(d, SkipReason::kVectorWithoutBase) <= 12 * WordsOf(d, 0x4) + 8 * WordsOf(d, 0x5),
      what);
  NEUROPOSE_FUZZ_CHECK(s.lines == 0 && s.time_wraps <= WordsOf(d, 0x8), what);
}

}  // namespace
}  // namespace neuropose::fuzz

NEUROPOSE_FUZZ_TARGET(FuzzEvt3) {
  using neuropose::events::EventFormat;
  static const neuropose::fuzz::ReaderRules rules{
      .format = EventFormat::kEvt3,
      .word_bytes = 2,
      .coordinate_range = 2048,
      // TIME_LOW (12 bits) may go back within one TIME_HIGH (4096 µs).
      .max_time_back = 4095,
      // A TIME_HIGH step back short of a wrap: at most half of 2^12 steps of 4096 µs.
      .time_step_back_us = int64_t{1} << 23,
      .max_trigger_id = 15,
      .options = neuropose::fuzz::RawOptions,
      .check_stats = neuropose::fuzz::CheckEvt3Stats,
      .round_trips = {EventFormat::kEvt3, EventFormat::kCsv},
  };
  return neuropose::fuzz::CheckReader(rules, data, size);
}
