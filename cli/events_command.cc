// neuropose events info FILE: what an event recording holds.
// neuropose events convert FILE --to csv|evt2|evt3|aedat4 --out FILE: re-encode it.
// neuropose events stack FILE --window-ms D --frames J [--stride N] [--start-ms T] --out F.png:
// one event stack drawn as an image.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "cli/commands.h"
#include "cli/event_flags.h"
#include "cli/stack_image.h"
#include "events/event_decoder.h"
#include "events/event_encoder.h"
#include "events/event_file.h"
#include "events/event_stack.h"
#include "io/output_file.h"

ABSL_FLAG(double, start_ms, 0,
          "events stack: draw the first stack with events starting at or after this many ms past "
          "the first frame's start");

namespace neuropose::cli {
namespace {

constexpr char kEventsUsage[] =
    "usage: neuropose events info FILE  (format, resolution, counts, times, rate, skips)\n"
    "       neuropose events convert FILE --to csv|evt2|evt3|aedat4 --out FILE\n"
    "       neuropose events stack FILE --window-ms 50 --frames 5 [--stride N] [--start-ms T] "
    "--out FILE.png";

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
    // In double: times from a file may be INT64_MIN and INT64_MAX, whose difference overflows.
    const double duration_s =
        (static_cast<double>(s.last_t_us) - static_cast<double>(s.first_t_us)) * 1e-6;
    std::printf("first_t_us: %lld\n", static_cast<long long>(s.first_t_us));
    std::printf("last_t_us: %lld\n", static_cast<long long>(s.last_t_us));
    std::printf("duration_s: %.6f\n", duration_s);
    if (duration_s > 0) {
      std::printf("rate_ev_per_s: %.0f\n", static_cast<double>(s.events) / duration_s);
    } else {
      std::printf("rate_ev_per_s: n/a (zero duration)\n");
    }
  }
  if (file->format == events::EventFormat::kEvt2 || file->format == events::EventFormat::kEvt3) {
    std::printf("time_wraps: %lld\n", static_cast<long long>(s.time_wraps));
    std::printf("time_steps_back: %lld\n", static_cast<long long>(s.time_steps_back));
    std::string words;
    for (int type = 0; type < 16; ++type) {
      if (s.word_types[type] == 0) continue;
      absl::StrAppend(&words, words.empty() ? "" : " ", events::WordTypeName(file->format, type),
                      "=", s.word_types[type]);
    }
    std::printf("words: %s\n", words.empty() ? "none" : words.c_str());
  } else if (file->format == events::EventFormat::kCsv) {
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
  absl::StatusOr<events::EncoderOptions> encoder_options =
      EncoderOptionsFromFlags(*format, input->sensor);
  if (!encoder_options.ok()) return Fail(std::string(encoder_options.status().message()));
  if (absl::Status distinct = io::CheckOutputsAreDistinct({{"input", path}}, {{"--out", out_path}});
      !distinct.ok()) {
    return Fail(std::string(distinct.message()));
  }
  absl::StatusOr<std::unique_ptr<io::OutputFile>> out = io::OutputFile::Open(out_path);
  if (!out.ok()) return Fail(std::string(out.status().message()));
  std::unique_ptr<events::EventEncoder> encoder = events::MakeEncoder(*format, *encoder_options);
  events::EncodingSink sink(*encoder, (*out)->stream());
  absl::StatusOr<events::DecodedFile> file = events::DecodeFile(path, sink);
  absl::Status status = file.ok() ? sink.Finish() : file.status();
  if (status.ok() && !sink.status().ok()) status = sink.status();
  if (status.ok()) status = (*out)->Commit();
  // On failure the output's destructor removes only its temporary file.
  if (!status.ok()) return Fail(std::string(status.message()));
  std::printf("%s: %lld events, %lld triggers (%lld dropped) -> %s (%s)\n", path.c_str(),
              static_cast<long long>(file->stats.events),
              static_cast<long long>(file->stats.triggers),
              static_cast<long long>(encoder->dropped_triggers()), out_path.c_str(),
              std::string(events::FormatName(*format)).c_str());
  return kExitOk;
}

// Stops forwarding events once the wanted stack has been drawn (the decoder still reads the
// rest of the file, cheaply).
class UntilDone : public events::EventSink {
 public:
  UntilDone(events::EventSink& sink, const bool& done) : sink_(sink), done_(done) {}
  void OnEvents(std::span<const events::CdEvent> events) override {
    if (!done_) sink_.OnEvents(events);
  }
  void OnTriggers(std::span<const events::TriggerEvent> triggers) override {
    if (!done_) sink_.OnTriggers(triggers);
  }

 private:
  events::EventSink& sink_;
  const bool& done_;
};

int RunStack(const std::string& path) {
  const std::string out_path = absl::GetFlag(FLAGS_out);
  if (out_path.empty()) return Fail(kEventsUsage);
  if (absl::Status distinct = io::CheckOutputsAreDistinct({{"input", path}}, {{"--out", out_path}});
      !distinct.ok()) {
    return Fail(std::string(distinct.message()));
  }
  const double window_ms = absl::GetFlag(FLAGS_window_ms);
  const int frames = absl::GetFlag(FLAGS_frames);
  const double start_ms = absl::GetFlag(FLAGS_start_ms);
  if (!(start_ms >= 0) || start_ms > 1e12) return Fail("--start-ms must be 0 or more");
  absl::StatusOr<int64_t> frame_us_or = FrameMicrosecondsFromFlags();
  if (!frame_us_or.ok()) return Fail(std::string(frame_us_or.status().message()));
  const int64_t frame_us = *frame_us_or;
  absl::StatusOr<events::FileHeaderInfo> input = events::ReadFileHeader(path);
  if (!input.ok()) return Fail(std::string(input.status().message()));
  if (!input->sensor.known()) {
    return Fail(path + ": the sensor size is unknown (no size in the header)");
  }
  const events::StackOptions options{.frame_us = frame_us,
                                     .frames = frames,
                                     .stride = absl::GetFlag(FLAGS_stride),
                                     .sensor = input->sensor};
  if (absl::Status valid = events::ValidateStackOptions(options); !valid.ok()) {
    return Fail(std::string(valid.message()));
  }
  const int64_t start_offset_us = std::llround(start_ms * 1000.0);
  bool done = false;
  absl::Status drawn;
  std::string summary;
  events::EventStacker* stacker_ptr = nullptr;
  events::EventStacker stacker(
      options,
      [&](const events::EventStack& stack) {
        if (done || stack.start_t_us - *stacker_ptr->origin_us() < start_offset_us) return;
        done = true;
        const cv::Mat image = DrawStack(stack);
        drawn = WriteImage(image, out_path);
        int64_t on = 0;
        for (int j = 0; j < stack.frames; ++j) {
          const std::span<const float> f = stack.frame(j);
          for (size_t i = stack.plane_size(); i < f.size(); ++i) on += static_cast<int64_t>(f[i]);
        }
        summary = absl::StrCat(
            path, ": stack ", stack.index, " t_us ", stack.start_t_us, "..", stack.end_t_us, " (",
            stack.frames, " frames of ", static_cast<double>(frame_us) / 1000.0, " ms, ",
            stack.events, " events, ", on, " ON) -> ", out_path, " (", image.cols, "x", image.rows,
            ", full brightness at ", SaturationCount(stack, 99.0), " events)");
      },
      [](const events::QuietStacks&) {});  // stacks without events are not drawn
  stacker_ptr = &stacker;
  UntilDone sink(stacker, done);
  absl::StatusOr<events::DecodedFile> file = events::DecodeFile(path, sink);
  if (!file.ok()) return Fail(std::string(file.status().message()));
  if (!stacker.status().ok()) return Fail(std::string(stacker.status().message()));
  if (!done) {
    const events::DecodeStats& s = file->stats;
    return Fail(absl::StrCat(
        path, ": no complete stack starting ", start_ms, " ms in (", s.events, " events over ",
        (static_cast<double>(s.last_t_us) - static_cast<double>(s.first_t_us)) / 1000.0,
        " ms; a stack needs ", window_ms,
        " ms of frames, each complete once a later event arrives)"));
  }
  if (!drawn.ok()) return Fail(std::string(drawn.message()));
  std::printf("%s\n", summary.c_str());
  return kExitOk;
}

}  // namespace

int RunEvents(const std::vector<std::string>& args) {
  if (args.size() != 2 || (args[0] != "info" && args[0] != "convert" && args[0] != "stack")) {
    return Fail(kEventsUsage);
  }
  if (args[0] == "info") return RunInfo(args[1]);
  if (args[0] == "stack") return RunStack(args[1]);
  return RunConvert(args[1]);
}

}  // namespace neuropose::cli
