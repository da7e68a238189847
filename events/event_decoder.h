// One streaming interface for every event file format: bytes go in, in pieces of any size, and
// batches of events come out to an EventSink. A decoder keeps bounded memory (a batch buffer
// and less than one word or one text line of carried bytes), so a file of any size or a
// network stream can be fed as it arrives: feeding one byte at a time gives exactly the events
// of feeding the whole file at once.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "events/event.h"

namespace neuropose::events {

enum class EventFormat { kEvt2, kEvt3, kCsv, kAedat4 };

// "evt2", "evt3", "csv", "aedat4" (the CLI's spelling) and the human one ("EVT 2.0", ...).
absl::string_view FormatId(EventFormat format);
absl::string_view FormatName(EventFormat format);
absl::StatusOr<EventFormat> ParseFormatId(absl::string_view id);

// The specification's name of a RAW word type (the top nibble), e.g. "VECT_12";
// "reserved_0x9" for a reserved one; "" for CSV and AEDAT 4 (no words).
std::string WordTypeName(EventFormat format, int type);

// Why a word (or text line, or AEDAT 4 element or packet) was skipped instead of giving an
// event.
enum class SkipReason {
  kReservedType,       // a word type the format reserves; AEDAT 4: a trigger type it does not name
  kOutsideSensor,      // an event whose pixel lies outside the sensor
  kVectorWithoutBase,  // EVT 3.0: VECT_12 / VECT_8 before any VECT_BASE_X
  kEventWithoutRow,    // EVT 3.0: EVT_ADDR_X / vector before any EVT_ADDR_Y
  kEventBeforeTime,    // a CD event or trigger before the first EVT_TIME_HIGH
  kNotInterpreted,     // OTHERS and CONTINUED words: vendor extensions, counted, not decoded;
                       // AEDAT 4: triggers other than the external input's edges
  kOtherStream,        // AEDAT 4: a packet of a stream not decoded (frames, IMU, other types, a
                       // second event or trigger stream), one per packet
  kTimeBackwards,      // AEDAT 4: an event or trigger earlier than the one before on its stream
  kCount,
};
inline constexpr int kSkipReasonCount = static_cast<int>(SkipReason::kCount);
absl::string_view SkipReasonName(SkipReason reason);

struct DecodeStats {
  int64_t bytes = 0;         // bytes fed, header included
  int64_t header_bytes = 0;  // of which the file header
  int64_t events = 0;        // CD events handed to the sink
  int64_t on_events = 0;     // of which polarity 1
  int64_t triggers = 0;      // trigger events handed to the sink
  int64_t first_t_us = 0;    // first and last CD event's time (0 when there is none)
  int64_t last_t_us = 0;
  // RAW formats: times the format's time counter wrapped (TIME_HIGH went back by more than half
  // its range, as at a wrap), and times it stepped back by less (a time that goes back: the
  // events keep the earlier times, and a stacker drops them as late).
  int64_t time_wraps = 0;
  int64_t time_steps_back = 0;
  int64_t lines = 0;  // CSV: text lines read
  // RAW formats: words seen of each 4-bit type (the type is the word's top nibble).
  std::array<int64_t, 16> word_types{};
  std::array<int64_t, kSkipReasonCount> skipped{};
  int64_t trailing_bytes = 0;  // bytes left at Finish that do not make a whole word or line

  int64_t skipped_total() const;
  int64_t skipped_for(SkipReason reason) const { return skipped[static_cast<int>(reason)]; }
};

struct DecoderOptions {
  // RAW formats: the stream starts with the "% ..." header (files do); false for a bare word
  // stream, e.g. chunks from a live camera.
  bool expect_header = true;
  // When known, overrides the header's size. Events outside the sensor are skipped (counted).
  // Unknown (and no size in the header): the format's range (2048 x 2048) is the limit.
  SensorSize sensor;
};

class EventDecoder {
 public:
  virtual ~EventDecoder() = default;
  virtual EventFormat format() const = 0;

  // Decodes `bytes` (any split of the stream), handing complete events to `sink` before it
  // returns. After an error every later call returns the same error.
  virtual absl::Status Feed(std::span<const uint8_t> bytes, EventSink& sink) = 0;
  // The end of the stream: DATA_LOSS when it stops inside a word, a header or a line (the
  // partial bytes are counted in stats().trailing_bytes), INVALID_ARGUMENT for a RAW stream
  // without a header.
  virtual absl::Status Finish(EventSink& sink) = 0;

  const DecodeStats& stats() const { return stats_; }
  // From the options, else the header; unknown until the header has been read.
  SensorSize sensor() const { return sensor_; }

  // Decodes a whole in-memory buffer: Feed, then Finish.
  absl::Status DecodeAll(std::span<const uint8_t> bytes, EventSink& sink);

 protected:
  static constexpr size_t kBatchEvents = 8192;
  // Room past kBatchEvents so that one word (a 12-event vector) never overflows the buffer.
  static constexpr size_t kBatchSlack = 16;

  EventDecoder();
  // Hands the pending CD events to the sink (and updates the stats).
  void FlushEvents(EventSink& sink);
  // Hands one trigger to the sink, after the pending CD events (stream order).
  void EmitTrigger(const TriggerEvent& trigger, EventSink& sink);
  void Skip(SkipReason reason, int64_t count = 1) {
    stats_.skipped[static_cast<int>(reason)] += count;
  }

  std::vector<CdEvent> batch_;  // kBatchEvents + kBatchSlack entries; batch_size_ in use
  size_t batch_size_ = 0;
  DecodeStats stats_;
  SensorSize sensor_;
  absl::Status status_;
};

// A decoder for the format.
std::unique_ptr<EventDecoder> MakeDecoder(EventFormat format, const DecoderOptions& options = {});

}  // namespace neuropose::events
