// libFuzzer target for the CSV / text event reader (events/csv_events.h); the checks are in
// fuzz/fuzz_checks.h.
#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "fuzz/fuzz_checks.h"

namespace neuropose::fuzz {
namespace {

using events::SkipReason;

// CSV has no header to give a sensor: an input starting with '#' (a comment line) takes one
// from its next two bytes (1 to 4081 pixels) through the options.
events::DecoderOptions CsvOptions(std::span<const uint8_t> input) {
  events::DecoderOptions options;
  if (input.size() >= 3 && input[0] == '#') options.sensor = {1 + 16 * input[1], 1 + 16 * input[2]};
  return options;
}

// One event or one skip per line at most; nothing of the RAW formats' counters.
void CheckCsvStats(const Decoded& d, std::span<const uint8_t> input) {
  const events::DecodeStats& s = d.stats;
  const std::string what = absl::StrCat("CSV stats: ", s.events, " events, ", s.lines, " lines, ",
                                        s.skipped_total(), " skipped");
  NEUROPOSE_FUZZ_CHECK(s.skipped_total() == s.skipped_for(SkipReason::kOutsideSensor) &&
                           s.triggers == 0 && s.time_wraps == 0 && s.header_bytes == 0 &&
                           s.trailing_bytes == 0,
                       what);
  for (const int64_t n : s.word_types) NEUROPOSE_FUZZ_CHECK(n == 0, what);
  NEUROPOSE_FUZZ_CHECK(s.events + s.skipped_total() <= s.lines, what);
  NEUROPOSE_FUZZ_CHECK(d.status.ok() || absl::IsInvalidArgument(d.status),
                       absl::StrCat("unexpected error ", d.status.ToString()));
  if (d.status.ok()) {
    // Every newline ends a line, and a last line without one is a line too.
    const int64_t newlines = std::count(input.begin(), input.end(), uint8_t{'\n'});
    const int64_t lines = newlines + (!input.empty() && input.back() != '\n' ? 1 : 0);
    NEUROPOSE_FUZZ_CHECK(s.lines == lines, absl::StrCat(what, "; expected ", lines, " lines"));
  }
}

}  // namespace
}  // namespace neuropose::fuzz

NEUROPOSE_FUZZ_TARGET(FuzzCsv) {
  using neuropose::events::EventFormat;
  static const neuropose::fuzz::ReaderRules rules{
      .format = EventFormat::kCsv,
      .word_bytes = 0,
      .coordinate_range = 65536,
      .max_time_back = -1,  // a CSV file's times are whatever it says
      .max_trigger_id = -1,
      .options = neuropose::fuzz::CsvOptions,
      .check_stats = neuropose::fuzz::CheckCsvStats,
      .round_trips = {EventFormat::kCsv},
  };
  return neuropose::fuzz::CheckReader(rules, data, size);
}
