#include "events/event_encoder.h"

#include "absl/strings/str_cat.h"
#include "events/aedat4_events.h"
#include "events/csv_events.h"
#include "events/raw_encoders.h"

namespace neuropose::events {

absl::StatusOr<Aedat4Compression> ParseAedat4Compression(absl::string_view name) {
  if (name == "none") return Aedat4Compression::kNone;
  if (name == "lz4") return Aedat4Compression::kLz4;
  if (name == "lz4-high") return Aedat4Compression::kLz4High;
  if (name == "zstd") return Aedat4Compression::kZstd;
  if (name == "zstd-high") return Aedat4Compression::kZstdHigh;
  return absl::InvalidArgumentError(absl::StrCat(
      "'", name, "' is not an AEDAT 4 compression (none, lz4, lz4-high, zstd, zstd-high)"));
}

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
