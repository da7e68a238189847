#include "events/raw_encoders.h"

#include <cstring>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "events/raw_format.h"

namespace neuropose::events {
namespace {

void PutWord32(uint32_t word, std::string& out) {
  char bytes[4];
  std::memcpy(bytes, &word, 4);
  out.append(bytes, 4);
}

void PutWord16(uint32_t word, std::string& out) {
  const uint16_t w = static_cast<uint16_t>(word);
  char bytes[2];
  std::memcpy(bytes, &w, 2);
  out.append(bytes, 2);
}

// The TIME_HIGH sequence of a RAW stream: `bits` of time high, wrapping; a decoder counts a
// wrap when TIME_HIGH goes back by more than half its range, so each wrap is written as the
// range's last value, then 0, as a camera that writes TIME_HIGH all the time does.
class TimeHighWriter {
 public:
  explicit TimeHighWriter(int bits) : bits_(bits), max_((int64_t{1} << bits) - 1) {}

  // Makes `full_high` (time >> the format's low bits, wraps included) current, calling
  // emit(high) for each TIME_HIGH word needed. Returns whether it changed.
  template <typename Emit>
  absl::StatusOr<bool> Ensure(int64_t full_high, Emit emit) {
    if (have_ && full_high == current_) return false;
    if (have_ && full_high < current_) {
      return absl::InvalidArgumentError("event times go back by more than one TIME_HIGH step");
    }
    const int64_t period = full_high >> bits_;
    const int64_t high = full_high & max_;
    if (!have_) {
      have_ = true;
      period_ = 0;
      high_ = period == 0 ? high : 0;
      emit(high_);
    }
    if (period - period_ > (int64_t{1} << 20)) {
      return absl::InvalidArgumentError("event times jump too far to encode");
    }
    while (period_ < period) {
      if (high_ != max_) emit(max_);
      emit(0);
      high_ = 0;
      ++period_;
    }
    if (high != high_) emit(high);
    high_ = high;
    current_ = full_high;
    return true;
  }

 private:
  const int bits_;
  const int64_t max_;
  bool have_ = false;
  int64_t current_ = 0;
  int64_t period_ = 0;
  int64_t high_ = 0;
};

absl::Status CheckEvent(const CdEvent& e, SensorSize sensor, size_t index) {
  const bool on_sensor = !sensor.known() || (e.x < sensor.width && e.y < sensor.height);
  if (e.t_us < 0 || e.x >= 2048 || e.y >= 2048 || e.polarity > 1 || !on_sensor) {
    return absl::InvalidArgumentError(absl::StrCat("event ", index, " (t ", e.t_us, ", x ", e.x,
                                                   ", y ", e.y, ", p ", e.polarity,
                                                   ") does not fit the format or the sensor"));
  }
  return absl::OkStatus();
}

class RawEncoder : public EventEncoder {
 public:
  absl::Status Finish(std::string& out) override {
    Header(out);
    return absl::OkStatus();
  }

 protected:
  RawEncoder(std::string header, int high_bits, SensorSize sensor)
      : header_(std::move(header)), high_(high_bits), sensor_(sensor) {}
  void Header(std::string& out) {
    if (header_written_) return;
    out += header_;
    header_written_ = true;
  }

  const std::string header_;
  bool header_written_ = false;
  TimeHighWriter high_;
  const SensorSize sensor_;
};

class Evt2Encoder final : public RawEncoder {
 public:
  explicit Evt2Encoder(const EncoderOptions& options)
      : RawEncoder(RawHeaderText("2.0", "EVT2", options.sensor), 28, options.sensor) {}
  EventFormat format() const override { return EventFormat::kEvt2; }

  absl::Status AddEvents(std::span<const CdEvent> events, std::string& out) override {
    Header(out);
    for (size_t i = 0; i < events.size(); ++i) {
      const CdEvent& e = events[i];
      RETURN_IF_ERROR(CheckEvent(e, sensor_, i));
      RETURN_IF_ERROR(Time(e.t_us, out));
      PutWord32((uint32_t{e.polarity} << 28) | (static_cast<uint32_t>(e.t_us & 0x3F) << 22) |
                    (uint32_t{e.x} << 11) | e.y,
                out);
    }
    return absl::OkStatus();
  }

  absl::Status AddTriggers(std::span<const TriggerEvent> triggers, std::string& out) override {
    Header(out);
    for (const TriggerEvent& trigger : triggers) {
      if (trigger.t_us < 0 || trigger.id > 0x1F || trigger.value > 1) {
        return absl::InvalidArgumentError("trigger does not fit EVT 2.0 (id 0-31, value 0-1)");
      }
      RETURN_IF_ERROR(Time(trigger.t_us, out));
      PutWord32((uint32_t{0xA} << 28) | (static_cast<uint32_t>(trigger.t_us & 0x3F) << 22) |
                    (uint32_t{trigger.id} << 8) | trigger.value,
                out);
    }
    return absl::OkStatus();
  }

 private:
  absl::Status Time(int64_t t, std::string& out) {
    absl::StatusOr<bool> changed = high_.Ensure(t >> 6, [&out](int64_t high) {
      PutWord32((uint32_t{0x8} << 28) | static_cast<uint32_t>(high), out);
    });
    return changed.status();
  }
};

class Evt3Encoder final : public RawEncoder {
 public:
  explicit Evt3Encoder(const EncoderOptions& options)
      : RawEncoder(RawHeaderText("3.0", "EVT3", options.sensor), 12, options.sensor) {}
  EventFormat format() const override { return EventFormat::kEvt3; }

  absl::Status AddEvents(std::span<const CdEvent> events, std::string& out) override {
    Header(out);
    size_t i = 0;
    while (i < events.size()) {
      const CdEvent& e = events[i];
      RETURN_IF_ERROR(CheckEvent(e, sensor_, i));
      RETURN_IF_ERROR(Time(e.t_us, out));
      if (!have_y_ || e.y != y_) {
        PutWord16(e.y, out);
        y_ = e.y;
        have_y_ = true;
      }
      // A run of events a vector can carry, in the input's order.
      size_t j = i + 1;
      while (j < events.size() && j - i < 256 && events[j].t_us == e.t_us && events[j].y == e.y &&
             events[j].polarity == e.polarity && events[j].x > events[j - 1].x &&
             events[j].x - events[j - 1].x <= 12 && CheckEvent(events[j], sensor_, j).ok()) {
        ++j;
      }
      const size_t run = j - i;
      const int span = events[j - 1].x - e.x + 1;
      if (run >= 3 && 1 + (span + 11) / 12 < static_cast<int>(run)) {
        PutWord16((uint32_t{0x3} << 12) | (uint32_t{e.polarity} << 11) | e.x, out);
        uint32_t base = e.x;
        size_t k = i;
        while (k < j) {
          const uint32_t width = events[j - 1].x - base + 1 <= 8 ? 8 : 12;
          uint32_t mask = 0;
          while (k < j && events[k].x < base + width) {
            mask |= 1u << (events[k].x - base);
            ++k;
          }
          PutWord16(((width == 8 ? uint32_t{0x5} : uint32_t{0x4}) << 12) | mask, out);
          base += width;
        }
        i = j;
        continue;
      }
      PutWord16((uint32_t{0x2} << 12) | (uint32_t{e.polarity} << 11) | e.x, out);
      ++i;
    }
    return absl::OkStatus();
  }

  absl::Status AddTriggers(std::span<const TriggerEvent> triggers, std::string& out) override {
    Header(out);
    for (const TriggerEvent& trigger : triggers) {
      if (trigger.t_us < 0 || trigger.id > 0xF || trigger.value > 1) {
        return absl::InvalidArgumentError("trigger does not fit EVT 3.0 (id 0-15, value 0-1)");
      }
      RETURN_IF_ERROR(Time(trigger.t_us, out));
      PutWord16((uint32_t{0xA} << 12) | (uint32_t{trigger.id} << 8) | trigger.value, out);
    }
    return absl::OkStatus();
  }

 private:
  absl::Status Time(int64_t t, std::string& out) {
    absl::StatusOr<bool> changed = high_.Ensure(t >> 12, [&out](int64_t high) {
      PutWord16((uint32_t{0x8} << 12) | static_cast<uint32_t>(high), out);
    });
    if (!changed.ok()) return changed.status();
    const uint32_t low = static_cast<uint32_t>(t & 0xFFF);
    // After a new TIME_HIGH always a TIME_LOW: the specification composes the time at TIME_LOW.
    if (*changed || !have_low_ || low != low_) {
      PutWord16((uint32_t{0x6} << 12) | low, out);
      low_ = low;
      have_low_ = true;
    }
    return absl::OkStatus();
  }

  bool have_low_ = false;
  uint32_t low_ = 0;
  bool have_y_ = false;
  uint16_t y_ = 0;
};

}  // namespace

std::unique_ptr<EventEncoder> MakeEvt2Encoder(const EncoderOptions& options) {
  return std::make_unique<Evt2Encoder>(options);
}

std::unique_ptr<EventEncoder> MakeEvt3Encoder(const EncoderOptions& options) {
  return std::make_unique<Evt3Encoder>(options);
}

}  // namespace neuropose::events
