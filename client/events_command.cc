// neuropose events info FILE: what an event recording holds.
// neuropose events convert FILE --to csv|evt2|evt3 --out FILE: re-encode it.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "client/commands.h"
#include "events/event_decoder.h"
#include "events/event_encoder.h"
#include "events/event_file.h"

ABSL_FLAG(std::string, to, "", "events convert: the output format, csv, evt2 or evt3");
ABSL_FLAG(std::string, out, "", "events convert: the output file");

namespace neuropose::client {
namespace {

constexpr char kEventsUsage[] =
    "usage: neuropose events info FILE  (format, resolution, counts, times, rate, skips)\n"
    "       neuropose events convert FILE --to csv|evt2|evt3 --out FILE";

int Fail(const std::string& message) {
  std::fprintf(stderr, "neuropose events: %s\n", message.c_str());
  return kExitUsage;
}

class DiscardSink : public events::EventSink {
 public:
  void OnEvents(std::span<const events::CdEvent>) override {}
  void OnTriggers(std::span<const events::TriggerEvent>) override {}
};

int RunInfo(const std::string& path) {
  DiscardSink sink;
  absl::StatusOr<events::DecodedFile> file = events::DecodeFile(path, sink);
  if (!file.ok()) return Fail(std::string(file.status().message()));
  const events::DecodeStats& s = file->stats;
  std::printf("file: %s\n", path.c_str());
  std::printf("format: %s (%s)\n", std::string(events::FormatName(file->format)).c_str(),
              std::string(events::FormatId(file->format)).c_str());
  if (file->sensor.known()) {
    std::printf("resolution: %dx%d\n", file->sensor.width, file->sensor.height);
  } else {
    std::printf("resolution: unknown\n");
  }
  std::printf("bytes: %lld (header %lld)\n", static_cast<long long>(s.bytes),
              static_cast<long long>(s.header_bytes));
  std::printf("events: %lld\n", static_cast<long long>(s.events));
  std::printf("on_events: %lld\n", static_cast<long long>(s.on_events));
  std::printf("off_events: %lld\n", static_cast<long long>(s.events - s.on_events));
  std::printf("triggers: %lld\n", static_cast<long long>(s.triggers));
  if (s.events > 0) {
    const int64_t duration = s.last_t_us - s.first_t_us;
    std::printf("first_t_us: %lld\n", static_cast<long long>(s.first_t_us));
    std::printf("last_t_us: %lld\n", static_cast<long long>(s.last_t_us));
    std::printf("duration_s: %.6f\n", static_cast<double>(duration) * 1e-6);
    if (duration > 0) {
      std::printf("rate_ev_per_s: %.0f\n",
                  static_cast<double>(s.events) / (static_cast<double>(duration) * 1e-6));
    } else {
      std::printf("rate_ev_per_s: n/a (zero duration)\n");
    }
  }
  if (file->format != events::EventFormat::kCsv) {
    std::printf("time_wraps: %lld\n", static_cast<long long>(s.time_wraps));
    std::string words;
    for (int type = 0; type < 16; ++type) {
      if (s.word_types[type] == 0) continue;
      absl::StrAppend(&words, words.empty() ? "" : " ", events::WordTypeName(file->format, type),
                      "=", s.word_types[type]);
    }
    std::printf("words: %s\n", words.empty() ? "none" : words.c_str());
  } else {
    std::printf("lines: %lld\n", static_cast<long long>(s.lines));
  }
  std::string skipped;
  for (int reason = 0; reason < events::kSkipReasonCount; ++reason) {
    if (s.skipped[reason] == 0) continue;
    absl::StrAppend(&skipped, skipped.empty() ? "" : " ",
                    events::SkipReasonName(static_cast<events::SkipReason>(reason)), "=",
                    s.skipped[reason]);
  }
  std::printf("skipped: %lld%s%s\n", static_cast<long long>(s.skipped_total()),
              skipped.empty() ? "" : " ", skipped.c_str());
  return kExitOk;
}

int RunConvert(const std::string& path) {
  const std::string to = absl::GetFlag(FLAGS_to);
  const std::string out_path = absl::GetFlag(FLAGS_out);
  if (to.empty() || out_path.empty()) return Fail(kEventsUsage);
  absl::StatusOr<events::EventFormat> format = events::ParseFormatId(to);
  if (!format.ok()) return Fail(std::string(format.status().message()));
  absl::StatusOr<events::FileHeaderInfo> input = events::ReadFileHeader(path);
  if (!input.ok()) return Fail(std::string(input.status().message()));
  std::ofstream out(out_path, std::ios::binary | std::ios::trunc);
  if (!out) return Fail("cannot write " + out_path);
  std::unique_ptr<events::EventEncoder> encoder =
      events::MakeEncoder(*format, {.sensor = input->sensor});
  events::EncodingSink sink(*encoder, out);
  absl::StatusOr<events::DecodedFile> file = events::DecodeFile(path, sink);
  absl::Status status = file.ok() ? sink.Finish() : file.status();
  if (status.ok() && !sink.status().ok()) status = sink.status();
  out.close();
  if (status.ok() && !out) status = absl::DataLossError("write failed");
  if (!status.ok()) {
    std::error_code ignored;
    std::filesystem::remove(out_path, ignored);
    return Fail(std::string(status.message()));
  }
  std::printf("%s: %lld events, %lld triggers (%lld dropped) -> %s (%s)\n", path.c_str(),
              static_cast<long long>(file->stats.events),
              static_cast<long long>(file->stats.triggers),
              static_cast<long long>(encoder->dropped_triggers()), out_path.c_str(),
              std::string(events::FormatName(*format)).c_str());
  return kExitOk;
}

}  // namespace

int RunEvents(const std::vector<std::string>& args) {
  if (args.size() != 2 || (args[0] != "info" && args[0] != "convert")) return Fail(kEventsUsage);
  if (args[0] == "info") return RunInfo(args[1]);
  return RunConvert(args[1]);
}

}  // namespace neuropose::client
