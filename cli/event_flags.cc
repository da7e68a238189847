#include "cli/event_flags.h"

#include <cmath>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"

ABSL_FLAG(std::string, out, "",
          "events convert, simulate: the output event file; events stack: the image");
ABSL_FLAG(std::string, to, "",
          "events convert, simulate: the output format, csv, evt2, evt3 or aedat4 (simulate: "
          "default from --out's extension)");
ABSL_FLAG(std::string, compression, "",
          "AEDAT 4 output: none, lz4 (default, as dv records), lz4-high, zstd or zstd-high");
ABSL_FLAG(double, window_ms, 50,
          "events stack, simulate: a stack's span δ in ms (J frames of δ/J)");
ABSL_FLAG(int, frames, 5, "events stack, simulate: frames per stack, J");
ABSL_FLAG(int, stride, 1, "events stack, simulate: frames from one stack's start to the next's");

namespace neuropose::cli {

absl::StatusOr<int64_t> FrameMicrosecondsFromFlags() {
  const double window_ms = absl::GetFlag(FLAGS_window_ms);
  const int frames = absl::GetFlag(FLAGS_frames);
  if (frames < 1) return absl::InvalidArgumentError("--frames must be at least 1");
  if (!(window_ms > 0) || window_ms > 1e9) {
    return absl::InvalidArgumentError("--window-ms must be positive");
  }
  const double window_us = window_ms * 1000.0;
  const int64_t frame_us = std::llround(window_us / frames);
  if (frame_us < 1 || std::abs(static_cast<double>(frame_us) * frames - window_us) > 1e-6) {
    return absl::InvalidArgumentError(absl::StrCat("--window-ms ", window_ms,
                                                   " does not split into ", frames,
                                                   " frames of whole microseconds"));
  }
  return frame_us;
}

absl::StatusOr<events::EncoderOptions> EncoderOptionsFromFlags(events::EventFormat format,
                                                               events::SensorSize sensor) {
  events::EncoderOptions options{.sensor = sensor};
  const std::string name = absl::GetFlag(FLAGS_compression);
  if (name.empty()) return options;
  if (format != events::EventFormat::kAedat4) {
    return absl::InvalidArgumentError("--compression applies to AEDAT 4 output only");
  }
  absl::StatusOr<events::Aedat4Compression> compression = events::ParseAedat4Compression(name);
  if (!compression.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown --compression: ", compression.status().message()));
  }
  options.aedat4_compression = *compression;
  return options;
}

}  // namespace neuropose::cli
