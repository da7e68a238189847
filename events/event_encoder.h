// Writers, one interface for every format: events (and triggers) go in, in time order, and
// the encoded bytes, header first, are appended to a string the caller drains.
#pragma once

#include <cstdint>
#include <memory>
#include <ostream>
#include <span>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "events/event.h"
#include "events/event_decoder.h"

namespace neuropose::events {

// How an AEDAT 4 file's packets are compressed (the IOHeader's CompressionType, same values):
// as they are, as LZ4 frames, or as zstd frames; the _HIGH kinds at a higher level.
enum class Aedat4Compression { kNone = 0, kLz4 = 1, kLz4High = 2, kZstd = 3, kZstdHigh = 4 };
// "none", "lz4", "lz4-high", "zstd", "zstd-high" (the CLI's spelling); INVALID_ARGUMENT
// listing them for anything else.
absl::StatusOr<Aedat4Compression> ParseAedat4Compression(absl::string_view name);

struct EncoderOptions {
  // Written to the header; events must lie inside it when known (RAW formats: within
  // 2048 x 2048 in any case). AEDAT 4 needs it for any event (its sizeX / sizeY).
  SensorSize sensor;
  // AEDAT 4: the packets' compression; LZ4, as dv records by default.
  Aedat4Compression aedat4_compression = Aedat4Compression::kLz4;
};

class EventEncoder {
 public:
  virtual ~EventEncoder() = default;
  virtual EventFormat format() const = 0;

  // Append the encoding to `out` (the header before the first bytes). Calls must follow the
  // stream's time order across both kinds. RAW formats can hold a time that goes back within
  // one TIME_HIGH step (EVT 2.0: 64 µs, EVT 3.0: 4096 µs); going back further, a negative
  // time, or an event that does not fit the format or the sensor is INVALID_ARGUMENT.
  virtual absl::Status AddEvents(std::span<const CdEvent> events, std::string& out) = 0;
  virtual absl::Status AddTriggers(std::span<const TriggerEvent> triggers, std::string& out) = 0;
  // Ends the stream (writes the header if nothing else was written).
  virtual absl::Status Finish(std::string& out) = 0;

  // Triggers a format cannot hold (CSV), left out.
  int64_t dropped_triggers() const { return dropped_triggers_; }

 protected:
  int64_t dropped_triggers_ = 0;
};

std::unique_ptr<EventEncoder> MakeEncoder(EventFormat format, const EncoderOptions& options = {});

// An EventSink that encodes what it receives to a stream (e.g. a file), in bounded memory.
// The first error stops it; status() reports it.
class EncodingSink : public EventSink {
 public:
  EncodingSink(EventEncoder& encoder, std::ostream& out) : encoder_(encoder), out_(out) {}
  void OnEvents(std::span<const CdEvent> events) override;
  void OnTriggers(std::span<const TriggerEvent> triggers) override;
  // Finishes the encoding and flushes; the first error of the whole run.
  absl::Status Finish();
  const absl::Status& status() const { return status_; }

 private:
  void Drain(bool force);

  EventEncoder& encoder_;
  std::ostream& out_;
  std::string buffer_;
  absl::Status status_;
};

}  // namespace neuropose::events
