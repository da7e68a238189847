// Flags shared by `neuropose events` and `neuropose simulate`, and their parsing.
#pragma once

#include <cstdint>
#include <string>

#include "absl/flags/declare.h"
#include "absl/status/statusor.h"
#include "events/event_encoder.h"

ABSL_DECLARE_FLAG(std::string, out);
ABSL_DECLARE_FLAG(std::string, to);
ABSL_DECLARE_FLAG(std::string, compression);
ABSL_DECLARE_FLAG(double, window_ms);
ABSL_DECLARE_FLAG(int, frames);
ABSL_DECLARE_FLAG(int, stride);

namespace neuropose::cli {

// γ in µs from --window-ms δ and --frames J: INVALID_ARGUMENT unless δ/J is a whole, positive
// number of microseconds.
absl::StatusOr<int64_t> FrameMicrosecondsFromFlags();

// Encoder options for `format` on a sensor: --compression (AEDAT 4 only; none, lz4, lz4-high,
// zstd, zstd-high), INVALID_ARGUMENT for an unknown name or a compression for another format.
absl::StatusOr<events::EncoderOptions> EncoderOptionsFromFlags(events::EventFormat format,
                                                               events::SensorSize sensor);

}  // namespace neuropose::cli
