// Event files: the format from the header or the name, and decoding a file in fixed-size
// chunks (bounded memory, whatever the file's size).
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "events/event_decoder.h"

namespace neuropose::events {

// From the file's first bytes (a RAW header naming EVT 2.0 or 3.0, AEDAT 4's "#!AER-DAT4.0"
// version line; UNIMPLEMENTED for other RAW and AEDAT versions) or, without either, its name
// (.csv, .txt, .aedat4). INVALID_ARGUMENT otherwise.
absl::StatusOr<EventFormat> DetectFormat(absl::string_view prefix, absl::string_view path);
// The same, reading the file's first 64 KiB; NOT_FOUND when it cannot be opened.
absl::StatusOr<EventFormat> DetectFileFormat(const std::string& path);

// The format an output file's name asks for: .csv/.txt, .raw (EVT 3.0, the denser), .aedat4.
absl::StatusOr<EventFormat> FormatForOutputName(absl::string_view path);

// The format and the sensor size its header gives (unknown for CSV), from the file's start (up
// to the header's end).
struct FileHeaderInfo {
  EventFormat format;
  SensorSize sensor;
};
absl::StatusOr<FileHeaderInfo> ReadFileHeader(const std::string& path);

struct DecodedFile {
  EventFormat format;
  SensorSize sensor;
  DecodeStats stats;
};

struct DecodeFileOptions {
  DecoderOptions decoder;
  size_t chunk_bytes = size_t{1} << 20;
};

// Decodes the whole file into `sink`, `chunk_bytes` at a time. The error names the file.
absl::StatusOr<DecodedFile> DecodeFile(const std::string& path, EventSink& sink,
                                       const DecodeFileOptions& options = {});

}  // namespace neuropose::events
