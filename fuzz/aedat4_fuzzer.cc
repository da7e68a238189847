// libFuzzer target for the iniVation AEDAT 4 reader (events/aedat4_events.h); the checks are in
// fuzz/fuzz_checks.h.
#include <cstddef>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "fuzz/fuzz_checks.h"

namespace neuropose::fuzz {
namespace {

using events::SkipReason;

events::DecoderOptions Aedat4Options(std::span<const uint8_t> /*input*/) { return {}; }

// No words and no lines; only the skip reasons AEDAT 4 gives; within a stream time never goes
// back (events, and triggers, each in their own order); events only with a known sensor; the
// errors it documents.
void CheckAedat4Stats(const Decoded& d, std::span<const uint8_t> /*input*/) {
  const events::DecodeStats& s = d.stats;
  const std::string what =
      absl::StrCat("AEDAT 4 stats: ", s.events, " events, ", s.triggers, " triggers, ",
                   s.skipped_total(), " skipped, status ", d.status.ToString());
  for (const int64_t n : s.word_types) NEUROPOSE_FUZZ_CHECK(n == 0, what);
  NEUROPOSE_FUZZ_CHECK(s.lines == 0 && s.time_wraps == 0, what);
  NEUROPOSE_FUZZ_CHECK(s.skipped_for(SkipReason::kVectorWithoutBase) == 0 &&
                           s.skipped_for(SkipReason::kEventWithoutRow) == 0 &&
                           s.skipped_for(SkipReason::kEventBeforeTime) == 0,
                       what);
  NEUROPOSE_FUZZ_CHECK(
      d.status.ok() || absl::IsInvalidArgument(d.status) || absl::IsDataLoss(d.status), what);
  // The header is whole or not counted: the version line, the size, at least a root offset.
  NEUROPOSE_FUZZ_CHECK(s.header_bytes == 0 || s.header_bytes >= 14 + 4 + 4, what);
  NEUROPOSE_FUZZ_CHECK(
      s.header_bytes > 0 || (s.events == 0 && s.triggers == 0 && s.skipped_total() == 0), what);
  NEUROPOSE_FUZZ_CHECK(s.events == 0 || d.sensor.known(), what);
  const auto& events = d.sink.events;
  for (size_t i = 1; i < events.size(); ++i) {
    NEUROPOSE_FUZZ_CHECK(
        events[i - 1].t_us <= events[i].t_us,
        absl::StrCat("event ", i, " at ", events[i].t_us, " after one at ", events[i - 1].t_us));
  }
  const auto& triggers = d.sink.triggers;
  for (size_t i = 0; i < triggers.size(); ++i) {
    NEUROPOSE_FUZZ_CHECK(triggers[i].id == 0, what);
    NEUROPOSE_FUZZ_CHECK(i == 0 || triggers[i - 1].t_us <= triggers[i].t_us,
                         absl::StrCat("trigger ", i, " at ", triggers[i].t_us, " after one at ",
                                      triggers[i - 1].t_us));
  }
  if (absl::IsDataLoss(d.status) && s.trailing_bytes > 0) {
    NEUROPOSE_FUZZ_CHECK(s.trailing_bytes <= s.bytes, what);
  }
}

}  // namespace
}  // namespace neuropose::fuzz

NEUROPOSE_FUZZ_TARGET(FuzzAedat4) {
  using neuropose::events::EventFormat;
  static const neuropose::fuzz::ReaderRules rules{
      .format = EventFormat::kAedat4,
      .word_bytes = 0,
      // int16 coordinates; events come only with a known sensor.
      .coordinate_range = 32768,
      // Events and triggers are separate streams, each in its own time order (checked above).
      .max_time_back = -1,
      .max_trigger_id = 0,
      .options = neuropose::fuzz::Aedat4Options,
      .check_stats = neuropose::fuzz::CheckAedat4Stats,
      .round_trips = {EventFormat::kAedat4, EventFormat::kCsv},
  };
  return neuropose::fuzz::CheckReader(rules, data, size);
}
