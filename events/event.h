// Event-camera data: contrast-detection (CD) events, external triggers, and the sink that
// decoders hand them to in batches.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace neuropose::events {

// One contrast-detection event: time in microseconds, pixel, polarity (1 = ON, brighter;
// 0 = OFF, darker).
struct CdEvent {
  int64_t t_us;
  uint16_t x;
  uint16_t y;
  uint8_t polarity;

  friend bool operator==(const CdEvent&, const CdEvent&) = default;
};

// An edge on an external trigger input: channel `id`, `value` 1 rising, 0 falling.
struct TriggerEvent {
  int64_t t_us;
  uint8_t id;
  uint8_t value;

  friend bool operator==(const TriggerEvent&, const TriggerEvent&) = default;
};

// Pixels across and down; 0 when unknown.
struct SensorSize {
  int width = 0;
  int height = 0;

  bool known() const { return width > 0 && height > 0; }
  friend bool operator==(const SensorSize&, const SensorSize&) = default;
};

// Receives decoded events in batches, in stream order: a decoder hands over every CD event
// before a later trigger and every trigger before a later CD event. The spans are valid only
// during the call.
class EventSink {
 public:
  virtual ~EventSink() = default;
  virtual void OnEvents(std::span<const CdEvent> events) = 0;
  virtual void OnTriggers(std::span<const TriggerEvent> triggers) = 0;
};

// Keeps everything (tests, small files).
class CollectingSink : public EventSink {
 public:
  void OnEvents(std::span<const CdEvent> batch) override {
    events.insert(events.end(), batch.begin(), batch.end());
    ++event_batches;
  }
  void OnTriggers(std::span<const TriggerEvent> batch) override {
    triggers.insert(triggers.end(), batch.begin(), batch.end());
  }

  std::vector<CdEvent> events;
  std::vector<TriggerEvent> triggers;
  int64_t event_batches = 0;
};

}  // namespace neuropose::events
