#include "events/evt3_decoder.h"

#include <bit>
#include <cstring>

#include "events/raw_format.h"

namespace neuropose::events {
namespace {

constexpr uint32_t kHalfTimeHighRange = uint32_t{1} << 11;  // TIME_HIGH's range / 2

// wraps * 2^24 + high * 2^12 + low, in unsigned arithmetic: garbage input with absurdly many
// wraps wraps around, it is not UB.
int64_t TimeOf(int64_t wraps, uint32_t high, uint32_t low) {
  return static_cast<int64_t>((static_cast<uint64_t>(wraps) << 24) + (uint64_t{high} << 12) + low);
}

class Evt3Decoder final : public RawDecoder {
 public:
  explicit Evt3Decoder(const DecoderOptions& options) : RawDecoder(2, "3.0", options) {}
  EventFormat format() const override { return EventFormat::kEvt3; }

 private:
  void DecodeWords(const uint8_t* data, size_t words, EventSink& sink) override;

  int64_t time_ = 0;        // wraps * 2^24 + high << 12 + low
  uint32_t time_high_ = 0;  // last TIME_HIGH
  uint32_t time_low_ = 0;
  uint32_t y_ = 0;
  uint32_t base_x_ = 0;
  uint8_t polarity_ = 0;
  bool have_time_ = false;
  bool have_y_ = false;
  bool have_base_ = false;
};

// One loop on purpose: the decoder's hot path (bench/events_bench.cc), with its state copied into
// locals so that every word type's case updates registers; split, the state would go back to
// memory at each call.
void Evt3Decoder::DecodeWords(const uint8_t* data, size_t words, EventSink& sink) {
  CdEvent* const out_begin = batch_.data();
  CdEvent* const out_limit = out_begin + kBatchEvents;
  CdEvent* out = out_begin + batch_size_;
  const uint32_t limit_x = limit_x_;
  const uint32_t limit_y = limit_y_;
  int64_t time = time_;
  uint32_t y = y_;
  uint32_t base_x = base_x_;
  uint8_t polarity = polarity_;
  // Whether events on the current row can be kept: a row and a time have been seen and the
  // row is on the sensor.
  uint32_t have_time = have_time_ ? 1 : 0;
  uint32_t have_y = have_y_ ? 1 : 0;
  uint32_t row_ok = have_y & have_time & static_cast<uint32_t>(y < limit_y);
  int64_t on_events = 0;
  int64_t outside = 0;
  int64_t xy_words = 0;
  int64_t x_words = 0;
  for (size_t i = 0; i < words; ++i) {
    uint16_t word;
    std::memcpy(&word, data + 2 * i, 2);
    if ((word & 0xD000) == 0) [[likely]] {
      // EVT_ADDR_Y (0x0) or EVT_ADDR_X (0x2), most of a stream's words: handled without
      // branching on which, so that their mix costs no mispredictions. An EVT_ADDR_Y word
      // also writes a (discarded) event into the batch's free slot.
      // Selections are arithmetic (0/1 and masks) so that the compiler emits no branch.
      const uint32_t is_x = (word >> 13) & 1;
      const uint32_t is_y = is_x ^ 1;
      const uint32_t v = word & 0x7FF;
      const uint32_t y_mask = 0u - is_y;
      y = (y & ~y_mask) | (v & y_mask);
      row_ok = (row_ok & is_x) | (have_time & static_cast<uint32_t>(v < limit_y) & is_y);
      have_y |= is_y;
      const uint32_t p = (word >> 11) & 1;
      *out = CdEvent{time, static_cast<uint16_t>(v), static_cast<uint16_t>(y),
                     static_cast<uint8_t>(p)};
      const uint32_t keep = is_x & row_ok & static_cast<uint32_t>(v < limit_x);
      out += keep;
      on_events += keep & p;
      ++xy_words;
      x_words += is_x;
      if ((is_x & (keep ^ 1)) != 0) [[unlikely]] {
        if (have_time == 0) {
          Skip(SkipReason::kEventBeforeTime);
        } else if (have_y == 0) {
          Skip(SkipReason::kEventWithoutRow);
        } else {
          ++outside;
        }
      }
      if (out >= out_limit) [[unlikely]] {
        batch_size_ = static_cast<size_t>(out - out_begin);
        FlushEvents(sink);
        out = out_begin;
      }
      continue;
    }
    const uint32_t type = word >> 12;
    ++stats_.word_types[type];
    switch (type) {
      case 0x3:
        base_x = word & 0x7FF;
        polarity = (word >> 11) & 1;
        have_base_ = true;
        break;
      case 0x4:
      case 0x5: {
        const uint32_t width = type == 0x4 ? 12 : 8;
        uint32_t mask = word & (type == 0x4 ? 0xFFF : 0xFF);
        if (!have_base_ || row_ok == 0) [[unlikely]] {
          const int n = std::popcount(mask);
          if (!have_base_) {
            Skip(SkipReason::kVectorWithoutBase, n);
          } else if (!have_time_) {
            Skip(SkipReason::kEventBeforeTime, n);
          } else if (have_y == 0) {
            Skip(SkipReason::kEventWithoutRow, n);
          } else {
            outside += n;
          }
        } else {
          if (base_x + width > limit_x) [[unlikely]] {
            // Keep only the bits on the sensor.
            const uint32_t keep = base_x >= limit_x ? 0 : limit_x - base_x;
            const uint32_t kept = mask & ((1u << keep) - 1);
            outside += std::popcount(mask) - std::popcount(kept);
            mask = kept;
          }
          on_events += polarity * std::popcount(mask);
          const uint16_t y16 = static_cast<uint16_t>(y);
          while (mask != 0) {
            const uint32_t bit = static_cast<uint32_t>(std::countr_zero(mask));
            mask &= mask - 1;
            *out++ = CdEvent{time, static_cast<uint16_t>(base_x + bit), y16, polarity};
          }
        }
        // Saturate far past the sensor so that a long run of vectors cannot overflow.
        base_x = base_x + width < 4096 ? base_x + width : 4096;
        break;
      }
      case 0x6:
        time_low_ = word & 0xFFF;
        time = TimeOf(stats_.time_wraps, time_high_, time_low_);
        break;
      case 0x8: {
        const uint32_t high = word & 0xFFF;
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
        if (have_time == 0) {
          have_time = 1;
          have_time_ = true;
          row_ok = have_y & static_cast<uint32_t>(y < limit_y);
        }
        time = TimeOf(stats_.time_wraps, time_high_, time_low_);
        break;
      }
      case 0xA:
        if (!have_time_) {
          Skip(SkipReason::kEventBeforeTime);
          break;
        }
        batch_size_ = static_cast<size_t>(out - out_begin);
        EmitTrigger(TriggerEvent{time, static_cast<uint8_t>((word >> 8) & 0xF),
                                 static_cast<uint8_t>(word & 1)},
                    sink);
        out = out_begin;
        break;
      case 0x7:
      case 0xE:
      case 0xF:
        Skip(SkipReason::kNotInterpreted);
        break;
      default:
        Skip(SkipReason::kReservedType);
        break;
    }
    if (out >= out_limit) [[unlikely]] {
      batch_size_ = static_cast<size_t>(out - out_begin);
      FlushEvents(sink);
      out = out_begin;
    }
  }
  batch_size_ = static_cast<size_t>(out - out_begin);
  time_ = time;
  y_ = y;
  have_y_ = have_y != 0;
  base_x_ = base_x;
  polarity_ = polarity;
  stats_.word_types[0x0] += xy_words - x_words;
  stats_.word_types[0x2] += x_words;
  stats_.on_events += on_events;
  Skip(SkipReason::kOutsideSensor, outside);
}

}  // namespace

std::unique_ptr<EventDecoder> MakeEvt3Decoder(const DecoderOptions& options) {
  return std::make_unique<Evt3Decoder>(options);
}

}  // namespace neuropose::events
