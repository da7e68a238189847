#include "events/event_file.h"

#include <algorithm>
#include <fstream>
#include <memory>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "events/aedat4_format.h"
#include "events/raw_format.h"

namespace neuropose::events {
namespace {

std::string Extension(absl::string_view path) {
  const size_t dot = path.rfind('.');
  const size_t slash = path.rfind('/');
  if (dot == absl::string_view::npos || (slash != absl::string_view::npos && dot < slash)) {
    return "";
  }
  return absl::AsciiStrToLower(path.substr(dot));
}

}  // namespace

absl::StatusOr<EventFormat> DetectFormat(absl::string_view prefix, absl::string_view path) {
  if (!prefix.empty() && prefix.front() == '%') return RawFormatFromPrefix(prefix);
  constexpr absl::string_view kAedat = "#!AER-DAT";
  if (absl::StartsWith(prefix, kAedat)) {
    const absl::string_view version_4 = aedat4::kVersionLine.substr(0, kAedat.size() + 3);
    const absl::string_view line = prefix.substr(0, version_4.size());
    if (absl::StartsWith(version_4, line)) return EventFormat::kAedat4;  // "#!AER-DAT4.0"
    const size_t end = prefix.find_first_of("\r\n", kAedat.size());
    return absl::UnimplementedError(absl::StrCat(
        "AEDAT ",
        absl::CEscape(prefix.substr(kAedat.size(), std::min<size_t>(end, 16) - kAedat.size())),
        " is not supported (AEDAT 4.0 is)"));
  }
  const std::string extension = Extension(path);
  if (extension == ".csv" || extension == ".txt") return EventFormat::kCsv;
  if (extension == ".raw") return RawFormatFromPrefix(prefix);
  if (extension == ".aedat4") return EventFormat::kAedat4;
  return absl::InvalidArgumentError(absl::StrCat(
      "cannot tell the event format of '", path,
      "': no Prophesee RAW header or AEDAT 4 version line, and not .csv/.txt/.raw/.aedat4"));
}

absl::StatusOr<EventFormat> DetectFileFormat(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open '", path, "'"));
  std::string prefix(size_t{1} << 16, '\0');
  in.read(prefix.data(), static_cast<std::streamsize>(prefix.size()));
  prefix.resize(static_cast<size_t>(in.gcount()));
  absl::StatusOr<EventFormat> format = DetectFormat(prefix, path);
  if (!format.ok()) {
    return absl::Status(format.status().code(),
                        absl::StrCat(path, ": ", format.status().message()));
  }
  return format;
}

absl::StatusOr<FileHeaderInfo> ReadFileHeader(const std::string& path) {
  ASSIGN_OR_RETURN(EventFormat format, DetectFileFormat(path));
  if (format == EventFormat::kCsv) return FileHeaderInfo{format, {}};
  std::ifstream in(path, std::ios::binary);
  // The decoder reads the header (and some events, dropped here), 64 KiB at a time until the
  // header is over (an AEDAT 4 IOHeader may be longer) or 32 MiB were read.
  class Discard : public EventSink {
    void OnEvents(std::span<const CdEvent>) override {}
    void OnTriggers(std::span<const TriggerEvent>) override {}
  } discard;
  std::unique_ptr<EventDecoder> decoder = MakeDecoder(format);
  std::vector<uint8_t> chunk(size_t{1} << 16);
  for (size_t read = 0; in && decoder->stats().header_bytes == 0 && read < (size_t{32} << 20);) {
    in.read(reinterpret_cast<char*>(chunk.data()), static_cast<std::streamsize>(chunk.size()));
    const size_t got = static_cast<size_t>(in.gcount());
    if (got == 0) break;
    read += got;
    if (absl::Status status = decoder->Feed(std::span<const uint8_t>(chunk.data(), got), discard);
        !status.ok()) {
      return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
    }
  }
  return FileHeaderInfo{format, decoder->sensor()};
}

absl::StatusOr<EventFormat> FormatForOutputName(absl::string_view path) {
  const std::string extension = Extension(path);
  if (extension == ".csv" || extension == ".txt") return EventFormat::kCsv;
  if (extension == ".raw") return EventFormat::kEvt3;
  if (extension == ".aedat4") return EventFormat::kAedat4;
  return absl::InvalidArgumentError(
      absl::StrCat("cannot tell the output format from '", path, "'"));
}

absl::StatusOr<DecodedFile> DecodeFile(const std::string& path, EventSink& sink,
                                       const DecodeFileOptions& options) {
  ASSIGN_OR_RETURN(EventFormat format, DetectFileFormat(path));
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open '", path, "'"));
  std::unique_ptr<EventDecoder> decoder = MakeDecoder(format, options.decoder);
  std::vector<uint8_t> chunk(options.chunk_bytes > 0 ? options.chunk_bytes : 1);
  absl::Status status;
  while (status.ok() && in) {
    in.read(reinterpret_cast<char*>(chunk.data()), static_cast<std::streamsize>(chunk.size()));
    const size_t got = static_cast<size_t>(in.gcount());
    if (got == 0) break;
    status = decoder->Feed(std::span<const uint8_t>(chunk.data(), got), sink);
  }
  if (status.ok() && in.bad()) status = absl::DataLossError("read error");
  if (status.ok()) status = decoder->Finish(sink);
  if (!status.ok()) {
    return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
  }
  return DecodedFile{format, decoder->sensor(), decoder->stats()};
}

}  // namespace neuropose::events
