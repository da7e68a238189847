// What EVT 2.0 and EVT 3.0 share: the Prophesee RAW file header ("% key value" ASCII lines
// before the binary words, ended by "% end" or by the first line that does not start with
// '%') and the streaming of fixed-size little-endian words across arbitrary byte splits.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "events/event_decoder.h"

namespace neuropose::events {

struct RawHeader {
  std::vector<std::pair<std::string, std::string>> fields;  // key, value, in file order
  std::string evt;    // "2.0", "3.0", "2.1", ... from "% evt" or "% format EVT3;..."; "" if none
  SensorSize sensor;  // from "% geometry WxH", "% format ...;width=;height=", else the plugin

  // One header line without its newline, "% key value".
  void AddLine(absl::string_view line);
  // The value of the first field `key`, or "".
  absl::string_view Get(absl::string_view key) const;
};

// The header's format, from a file's first bytes: INVALID_ARGUMENT when they do not start
// with a RAW header naming EVT 2.0 or 3.0.
absl::StatusOr<EventFormat> RawFormatFromPrefix(absl::string_view prefix);

// The header line for an encoder's output.
std::string RawHeaderText(absl::string_view evt, absl::string_view format, SensorSize sensor);

// A RAW decoder: header, then whole words to DecodeWords.
class RawDecoder : public EventDecoder {
 public:
  absl::Status Feed(std::span<const uint8_t> bytes, EventSink& sink) final;
  absl::Status Finish(EventSink& sink) final;
  const RawHeader& header() const { return header_; }

 protected:
  RawDecoder(size_t word_bytes, absl::string_view evt, const DecoderOptions& options);
  // Decodes `words` whole words at `data` (unaligned, little-endian).
  virtual void DecodeWords(const uint8_t* data, size_t words, EventSink& sink) = 0;
  // Decoding limits: the sensor when known, else the format's 2048 x 2048.
  uint32_t limit_x_ = 2048;
  uint32_t limit_y_ = 2048;

 private:
  // Consumes header bytes; returns how many, or sets status_.
  size_t ConsumeHeader(std::span<const uint8_t> bytes);
  absl::Status EndHeader();

  const size_t word_bytes_;
  const std::string expected_evt_;
  const DecoderOptions options_;
  RawHeader header_;
  bool in_body_ = false;
  bool line_start_ = true;
  std::string line_;
  uint8_t carry_[8] = {};
  size_t carry_size_ = 0;
};

}  // namespace neuropose::events
