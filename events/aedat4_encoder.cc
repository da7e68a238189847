#include <limits>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "events/aedat4_events.h"
#include "events/aedat4_format.h"
#include "events/aedat4_generated.h"

namespace neuropose::events {
namespace {

namespace fb = ::neuropose::events::aedat4::fb;

constexpr int32_t kEventStream = 0;
constexpr int32_t kTriggerStream = 1;

class Aedat4Encoder final : public EventEncoder {
 public:
  explicit Aedat4Encoder(const EncoderOptions& options)
      : sensor_(options.sensor), compression_(options.aedat4_compression) {}
  EventFormat format() const override { return EventFormat::kAedat4; }

  absl::Status AddEvents(std::span<const CdEvent> events, std::string& out) override {
    RETURN_IF_ERROR(Start(out));
    if (events.empty()) return absl::OkStatus();
    if (!sensor_.known()) {
      return absl::InvalidArgumentError(
          "AEDAT 4 needs the sensor size (EncoderOptions.sensor) for its event stream's sizeX / "
          "sizeY");
    }
    RETURN_IF_ERROR(FlushTriggers(out));
    for (size_t i = 0; i < events.size(); ++i) {
      const CdEvent& e = events[i];
      if (e.x >= sensor_.width || e.y >= sensor_.height || e.polarity > 1) {
        return absl::InvalidArgumentError(absl::StrCat(
            "event ", i, " (t ", e.t_us, ", x ", e.x, ", y ", e.y, ", p ", e.polarity,
            ") does not fit the ", sensor_.width, "x", sensor_.height, " sensor or polarity 0/1"));
      }
      if (e.t_us < last_event_t_) {
        return absl::InvalidArgumentError(
            absl::StrCat("event ", i, " at t ", e.t_us, " us is before the previous one at ",
                         last_event_t_, " us: an AEDAT 4 stream is in time order"));
      }
      last_event_t_ = e.t_us;
      events_.push_back(e);
      if (events_.size() == kAedat4PacketElements) {
        RETURN_IF_ERROR(FlushEvents(out));
      }
    }
    return absl::OkStatus();
  }

  absl::Status AddTriggers(std::span<const TriggerEvent> triggers, std::string& out) override {
    RETURN_IF_ERROR(Start(out));
    for (size_t i = 0; i < triggers.size(); ++i) {
      const TriggerEvent& trigger = triggers[i];
      if (trigger.value > 1) {
        return absl::InvalidArgumentError(
            absl::StrCat("trigger ", i, " has value ", trigger.value, " (0 falling, 1 rising)"));
      }
      if (trigger.id != 0) {
        // AEDAT 4 names the edges of one external input.
        ++dropped_triggers_;
        continue;
      }
      if (trigger.t_us < last_trigger_t_) {
        return absl::InvalidArgumentError(absl::StrCat(
            "trigger ", i, " at t ", trigger.t_us, " us is before the previous one at ",
            last_trigger_t_, " us: an AEDAT 4 stream is in time order"));
      }
      RETURN_IF_ERROR(FlushEvents(out));
      last_trigger_t_ = trigger.t_us;
      triggers_.push_back(trigger);
      if (triggers_.size() == kAedat4PacketElements) {
        RETURN_IF_ERROR(FlushTriggers(out));
      }
    }
    return absl::OkStatus();
  }

  absl::Status Finish(std::string& out) override {
    RETURN_IF_ERROR(Start(out));
    RETURN_IF_ERROR(FlushEvents(out));
    return FlushTriggers(out);
  }

 private:
  absl::Status Start(std::string& out) {
    if (started_) return absl::OkStatus();
    if (sensor_.known() && (sensor_.width > 32767 || sensor_.height > 32767)) {
      return absl::InvalidArgumentError(absl::StrCat("a ", sensor_.width, "x", sensor_.height,
                                                     " sensor does not fit AEDAT 4's int16 x, y"));
    }
    const int compression = static_cast<int>(compression_);
    if (compression < 0 || compression > 4) {
      return absl::InvalidArgumentError(absl::StrCat("unknown AEDAT 4 compression ", compression));
    }
    const aedat4::InfoStreamSpec streams[] = {
        {.id = kEventStream,
         .type = aedat4::kEventsId,
         .output_name = "events",
         .description = "Array of events (polarity ON/OFF).",
         .size = sensor_},
        {.id = kTriggerStream,
         .type = aedat4::kTriggersId,
         .output_name = "triggers",
         .description = "External triggers.",
         .size = {}},
    };
    out += aedat4::FileStart(compression_, aedat4::InfoNodeXml(streams, compression_));
    started_ = true;
    return absl::OkStatus();
  }

  absl::Status FlushEvents(std::string& out) {
    if (events_.empty()) return absl::OkStatus();
    builder_.Clear();
    fb::Event* elements = nullptr;
    const auto vector = builder_.CreateUninitializedVectorOfStructs(events_.size(), &elements);
    for (const CdEvent& e : events_) {
      *elements++ =
          fb::Event(e.t_us, static_cast<int16_t>(e.x), static_cast<int16_t>(e.y), e.polarity == 1);
    }
    builder_.FinishSizePrefixed(fb::CreateEventPacket(builder_, vector), aedat4::kEventsId);
    events_.clear();
    return Write(kEventStream, out);
  }

  absl::Status FlushTriggers(std::string& out) {
    if (triggers_.empty()) return absl::OkStatus();
    builder_.Clear();
    std::vector<flatbuffers::Offset<fb::Trigger>> offsets;
    offsets.reserve(triggers_.size());
    for (const TriggerEvent& trigger : triggers_) {
      offsets.push_back(fb::CreateTrigger(builder_, trigger.t_us,
                                          trigger.value == 1
                                              ? fb::TriggerType::EXTERNAL_SIGNAL_RISING_EDGE
                                              : fb::TriggerType::EXTERNAL_SIGNAL_FALLING_EDGE));
    }
    builder_.FinishSizePrefixed(fb::CreateTriggerPacket(builder_, builder_.CreateVector(offsets)),
                                aedat4::kTriggersId);
    triggers_.clear();
    return Write(kTriggerStream, out);
  }

  absl::Status Write(int32_t stream, std::string& out) {
    return compressor_.AppendPacket(
        stream, std::span<const uint8_t>(builder_.GetBufferPointer(), builder_.GetSize()),
        compression_, out);
  }

  const SensorSize sensor_;
  const Aedat4Compression compression_;
  bool started_ = false;
  // Pending elements of one stream at a time: a packet is closed when the other kind arrives.
  std::vector<CdEvent> events_;
  std::vector<TriggerEvent> triggers_;
  int64_t last_event_t_ = std::numeric_limits<int64_t>::min();
  int64_t last_trigger_t_ = std::numeric_limits<int64_t>::min();
  flatbuffers::FlatBufferBuilder builder_{size_t{1} << 16};
  aedat4::Compressor compressor_;
};

}  // namespace

std::unique_ptr<EventEncoder> MakeAedat4Encoder(const EncoderOptions& options) {
  return std::make_unique<Aedat4Encoder>(options);
}

}  // namespace neuropose::events
