#include "events/event_decoder.h"

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "events/aedat4_events.h"
#include "events/csv_events.h"
#include "events/evt2_decoder.h"
#include "events/evt3_decoder.h"

namespace neuropose::events {

absl::string_view FormatId(EventFormat format) {
  switch (format) {
    case EventFormat::kEvt2:
      return "evt2";
    case EventFormat::kEvt3:
      return "evt3";
    case EventFormat::kCsv:
      return "csv";
    case EventFormat::kAedat4:
      return "aedat4";
  }
  return "unknown";
}

absl::string_view FormatName(EventFormat format) {
  switch (format) {
    case EventFormat::kEvt2:
      return "Prophesee RAW EVT 2.0";
    case EventFormat::kEvt3:
      return "Prophesee RAW EVT 3.0";
    case EventFormat::kCsv:
      return "CSV t,x,y,p";
    case EventFormat::kAedat4:
      return "iniVation AEDAT 4";
  }
  return "unknown";
}

absl::StatusOr<EventFormat> ParseFormatId(absl::string_view id) {
  if (id == "evt2") return EventFormat::kEvt2;
  if (id == "evt3") return EventFormat::kEvt3;
  if (id == "csv") return EventFormat::kCsv;
  if (id == "aedat4") return EventFormat::kAedat4;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown event format '", id, "'; known: csv, evt2, evt3, aedat4"));
}

std::string WordTypeName(EventFormat format, int type) {
  static constexpr const char* kEvt2[16] = {
      "CD_OFF",        "CD_ON", nullptr,       nullptr, nullptr, nullptr, nullptr,  nullptr,
      "EVT_TIME_HIGH", nullptr, "EXT_TRIGGER", nullptr, nullptr, nullptr, "OTHERS", "CONTINUED"};
  static constexpr const char* kEvt3[16] = {
      "EVT_ADDR_Y",   nullptr,       "EVT_ADDR_X",    "VECT_BASE_X", "VECT_12",     "VECT_8",
      "EVT_TIME_LOW", "CONTINUED_4", "EVT_TIME_HIGH", nullptr,       "EXT_TRIGGER", nullptr,
      nullptr,        nullptr,       "OTHERS",        "CONTINUED_12"};
  if ((format != EventFormat::kEvt2 && format != EventFormat::kEvt3) || type < 0 || type > 15) {
    return "";
  }
  const char* name = (format == EventFormat::kEvt2 ? kEvt2 : kEvt3)[type];
  if (name != nullptr) return name;
  return absl::StrCat("reserved_0x", absl::Hex(type));
}

absl::string_view SkipReasonName(SkipReason reason) {
  switch (reason) {
    case SkipReason::kReservedType:
      return "reserved_type";
    case SkipReason::kOutsideSensor:
      return "outside_sensor";
    case SkipReason::kVectorWithoutBase:
      return "vector_without_base";
    case SkipReason::kEventWithoutRow:
      return "event_without_row";
    case SkipReason::kEventBeforeTime:
      return "event_before_time_high";
    case SkipReason::kNotInterpreted:
      return "not_interpreted";
    case SkipReason::kOtherStream:
      return "other_stream";
    case SkipReason::kTimeBackwards:
      return "time_backwards";
    case SkipReason::kCount:
      break;
  }
  return "unknown";
}

int64_t DecodeStats::skipped_total() const {
  int64_t total = 0;
  for (const int64_t n : skipped) total += n;
  return total;
}

EventDecoder::EventDecoder() : batch_(kBatchEvents + kBatchSlack) {}

absl::Status EventDecoder::DecodeAll(std::span<const uint8_t> bytes, EventSink& sink) {
  RETURN_IF_ERROR(Feed(bytes, sink));
  return Finish(sink);
}

void EventDecoder::FlushEvents(EventSink& sink) {
  if (batch_size_ == 0) return;
  const std::span<const CdEvent> events(batch_.data(), batch_size_);
  if (stats_.events == 0) stats_.first_t_us = events.front().t_us;
  stats_.last_t_us = events.back().t_us;
  stats_.events += static_cast<int64_t>(batch_size_);
  batch_size_ = 0;
  sink.OnEvents(events);
}

void EventDecoder::EmitTrigger(const TriggerEvent& trigger, EventSink& sink) {
  FlushEvents(sink);
  ++stats_.triggers;
  sink.OnTriggers(std::span<const TriggerEvent>(&trigger, 1));
}

std::unique_ptr<EventDecoder> MakeDecoder(EventFormat format, const DecoderOptions& options) {
  switch (format) {
    case EventFormat::kEvt2:
      return MakeEvt2Decoder(options);
    case EventFormat::kEvt3:
      return MakeEvt3Decoder(options);
    case EventFormat::kCsv:
      return MakeCsvDecoder(options);
    case EventFormat::kAedat4:
      return MakeAedat4Decoder(options);
  }
  return nullptr;
}

}  // namespace neuropose::events
