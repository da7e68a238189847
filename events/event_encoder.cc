#include "events/event_encoder.h"

#include "events/aedat4_events.h"
#include "events/csv_events.h"
#include "events/raw_encoders.h"

namespace neuropose::events {

std::unique_ptr<EventEncoder> MakeEncoder(EventFormat format, const EncoderOptions& options) {
  switch (format) {
    case EventFormat::kEvt2:
      return MakeEvt2Encoder(options);
    case EventFormat::kEvt3:
      return MakeEvt3Encoder(options);
    case EventFormat::kCsv:
      return MakeCsvEncoder(options);
    case EventFormat::kAedat4:
      return MakeAedat4Encoder(options);
  }
  return nullptr;
}

void EncodingSink::OnEvents(std::span<const CdEvent> events) {
  if (!status_.ok()) return;
  status_ = encoder_.AddEvents(events, buffer_);
  Drain(false);
}

void EncodingSink::OnTriggers(std::span<const TriggerEvent> triggers) {
  if (!status_.ok()) return;
  status_ = encoder_.AddTriggers(triggers, buffer_);
  Drain(false);
}

absl::Status EncodingSink::Finish() {
  if (status_.ok()) status_ = encoder_.Finish(buffer_);
  Drain(true);
  return status_;
}

void EncodingSink::Drain(bool force) {
  if (buffer_.size() < (1 << 20) && !force) return;
  out_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
  buffer_.clear();
  if (!out_ && status_.ok()) status_ = absl::DataLossError("write failed");
}

}  // namespace neuropose::events
