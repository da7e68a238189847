#include "events/evt2_decoder.h"

#include <cstring>

#include "events/raw_format.h"

namespace neuropose::events {
namespace {

constexpr uint32_t kHalfTimeHighRange = uint32_t{1} << 27;  // TIME_HIGH's range / 2

class Evt2Decoder final : public RawDecoder {
 public:
  explicit Evt2Decoder(const DecoderOptions& options) : RawDecoder(4, "2.0", options) {}
  EventFormat format() const override { return EventFormat::kEvt2; }

 private:
  void DecodeWords(const uint8_t* data, size_t words, EventSink& sink) override;

  int64_t time_base_ = 0;  // wraps * 2^34 + TIME_HIGH << 6
  uint32_t time_high_ = 0;
  bool have_time_ = false;
};

// One loop on purpose: the decoder's hot path (bench/events_bench.cc), its state in locals
// (see Evt3Decoder::DecodeWords).
void Evt2Decoder::DecodeWords(const uint8_t* data, size_t words, EventSink& sink) {
  CdEvent* const out_begin = batch_.data();
  CdEvent* const out_limit = out_begin + kBatchEvents;
  CdEvent* out = out_begin + batch_size_;
  const uint32_t limit_x = limit_x_;
  const uint32_t limit_y = limit_y_;
  int64_t time_base = time_base_;
  int64_t cd_words = 0;
  int64_t on_words = 0;
  int64_t on_events = 0;
  int64_t outside = 0;
  for (size_t i = 0; i < words; ++i) {
    uint32_t word;
    std::memcpy(&word, data + 4 * i, 4);
    const uint32_t type = word >> 28;
    if (type <= 1) [[likely]] {
      ++cd_words;
      on_words += type;
      const uint32_t x = (word >> 11) & 0x7FF;
      const uint32_t y = word & 0x7FF;
      if (x >= limit_x || y >= limit_y || !have_time_) [[unlikely]] {
        if (!have_time_) {
          Skip(SkipReason::kEventBeforeTime);
        } else {
          ++outside;
        }
        continue;
      }
      *out++ = CdEvent{time_base + ((word >> 22) & 0x3F), static_cast<uint16_t>(x),
                       static_cast<uint16_t>(y), static_cast<uint8_t>(type)};
      on_events += type;
      if (out >= out_limit) [[unlikely]] {
        batch_size_ = static_cast<size_t>(out - out_begin);
        FlushEvents(sink);
        out = out_begin;
      }
      continue;
    }
    ++stats_.word_types[type];
    switch (type) {
      case 0x8: {
        const uint32_t high = word & 0x0FFFFFFF;
        if (have_time_ && high < time_high_) {
          // A wrap goes from near the top of the range to near 0; a shorter step back is not
          // one (counting it as one would jump time forward by a whole period).
          if (time_high_ - high > kHalfTimeHighRange) {
            ++stats_.time_wraps;
          } else {
            ++stats_.time_steps_back;
          }
        }
        time_high_ = high;
        have_time_ = true;
        // Unsigned: garbage input with absurdly many wraps wraps around, it is not UB.
        time_base = static_cast<int64_t>((static_cast<uint64_t>(stats_.time_wraps) << 34) +
                                         (uint64_t{high} << 6));
        break;
      }
      case 0xA: {
        if (!have_time_) {
          Skip(SkipReason::kEventBeforeTime);
          break;
        }
        batch_size_ = static_cast<size_t>(out - out_begin);
        EmitTrigger(
            TriggerEvent{time_base + ((word >> 22) & 0x3F),
                         static_cast<uint8_t>((word >> 8) & 0x1F), static_cast<uint8_t>(word & 1)},
            sink);
        out = out_begin;
        break;
      }
      case 0xE:
      case 0xF:
        Skip(SkipReason::kNotInterpreted);
        break;
      default:
        Skip(SkipReason::kReservedType);
        break;
    }
  }
  batch_size_ = static_cast<size_t>(out - out_begin);
  time_base_ = time_base;
  stats_.word_types[0] += cd_words - on_words;
  stats_.word_types[1] += on_words;
  stats_.on_events += on_events;
  Skip(SkipReason::kOutsideSensor, outside);
}

}  // namespace

std::unique_ptr<EventDecoder> MakeEvt2Decoder(const DecoderOptions& options) {
  return std::make_unique<Evt2Decoder>(options);
}

}  // namespace neuropose::events
