#include "events/event_stack.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/status_macros.h"

namespace neuropose::events {
namespace {

constexpr int kMaxFrames = 1024;

// floor(a / b) for b > 0.
int64_t FloorDiv(int64_t a, int64_t b) {
  const int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;
}

}  // namespace

absl::Status ValidateStackOptions(const StackOptions& options) {
  if (options.frame_us <= 0 || options.frame_us > kMaxFrameUs) {
    return absl::InvalidArgumentError(absl::StrCat("frame length must be 1..", kMaxFrameUs,
                                                   " us, got ", options.frame_us, " us"));
  }
  if (options.frames < 1 || options.frames > kMaxFrames) {
    return absl::InvalidArgumentError(
        absl::StrCat("frames per stack must be 1..", kMaxFrames, ", got ", options.frames));
  }
  if (options.stride < 1 || options.stride > kMaxStride) {
    return absl::InvalidArgumentError(
        absl::StrCat("stride must be 1..", kMaxStride, " frames, got ", options.stride));
  }
  if (options.sensor.width < 0 || options.sensor.height < 0 ||
      (options.sensor.width > 0) != (options.sensor.height > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad sensor size ", options.sensor.width, "x", options.sensor.height));
  }
  if (options.sensor.known()) {
    RETURN_IF_ERROR(ValidateStackSensor(options.sensor, options.frames));
  }
  if (options.origin_us.has_value() &&
      (*options.origin_us < kMinEventTimeUs || *options.origin_us > kMaxEventTimeUs)) {
    return absl::InvalidArgumentError(absl::StrCat("origin ", *options.origin_us, " us is outside ",
                                                   kMinEventTimeUs, "..", kMaxEventTimeUs, " us"));
  }
  if (!(options.max_count >= 0)) {
    return absl::InvalidArgumentError("max_count must be 0 (no cap) or positive");
  }
  return absl::OkStatus();
}

absl::Status ValidateStackSensor(SensorSize sensor, int frames) {
  if (sensor.width < 1 || sensor.height < 1 || sensor.width > kMaxSensorSide ||
      sensor.height > kMaxSensorSide) {
    return absl::InvalidArgumentError(absl::StrCat("bad sensor size ", sensor.width, "x",
                                                   sensor.height, ": each side must be 1..",
                                                   kMaxSensorSide, " pixels"));
  }
  // 2·J frames of 2·H·W floats; every factor is bounded, so the product fits in 64 bits.
  const int64_t bytes = int64_t{2} * frames * EventStack::kChannels * sensor.width * sensor.height *
                        static_cast<int64_t>(sizeof(float));
  if (bytes > kMaxStackerBytes) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "stacks of %d frames at %dx%d need a %.1f GiB frame buffer, over the limit of %d GiB",
        frames, sensor.width, sensor.height, static_cast<double>(bytes) / (1 << 30),
        static_cast<int>(kMaxStackerBytes >> 30)));
  }
  return absl::OkStatus();
}

EventStacker::EventStacker(const StackOptions& options, StackConsumer consumer,
                           QuietStacksConsumer quiet)
    : options_(options),
      consumer_(std::move(consumer)),
      quiet_(std::move(quiet)),
      status_(ValidateStackOptions(options)),
      cap_(options.max_count > 0 ? options.max_count : std::numeric_limits<float>::infinity()) {
  if (!status_.ok()) return;
  capacity_ = 2 * options_.frames;
  if (options_.sensor.known()) status_ = SetSensor(options_.sensor);
  if (status_.ok() && options_.origin_us.has_value() && options_.sensor.known()) {
    Start(*options_.origin_us);
  }
}

absl::Status EventStacker::SetSensor(SensorSize sensor) {
  if (!sensor.known()) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad sensor size ", sensor.width, "x", sensor.height));
  }
  if (width_ > 0) {
    if (sensor.width == width_ && sensor.height == height_) return absl::OkStatus();
    return absl::FailedPreconditionError(absl::StrCat("the stacker's sensor is already ", width_,
                                                      "x", height_, ", not ", sensor.width, "x",
                                                      sensor.height));
  }
  if (stats_.events > 0) {
    return absl::FailedPreconditionError("the sensor size came after the first event");
  }
  RETURN_IF_ERROR(ValidateStackSensor(sensor, options_.frames));
  width_ = sensor.width;
  height_ = sensor.height;
  options_.sensor = sensor;
  plane_ = static_cast<size_t>(width_) * static_cast<size_t>(height_);
  frame_floats_ = EventStack::kChannels * plane_;
  buffer_ = ZeroedFloats(static_cast<size_t>(capacity_) * frame_floats_);
  slot_events_.assign(static_cast<size_t>(capacity_), 0);
  slot_cells_.assign(static_cast<size_t>(capacity_), {});
  if (options_.origin_us.has_value() && !started_) Start(*options_.origin_us);
  return absl::OkStatus();
}

std::optional<int64_t> EventStacker::origin_us() const {
  if (!started_) return std::nullopt;
  return origin_;
}

void EventStacker::Start(int64_t origin_us) {
  started_ = true;
  origin_ = origin_us;
  current_ = 0;
  base_ = 0;
  next_stack_ = 0;
  cur_start_ = origin_;
  cur_end_ = origin_ + options_.frame_us;
  cur_count_ = 0;
  last_nonempty_ = -1;
  cur_ = buffer_.data();
  cur_cells_ = &slot_cells_[0];
  slot_events_[0] = 0;
}

void EventStacker::OnEvents(std::span<const CdEvent> events) {
  stats_.events += static_cast<int64_t>(events.size());
  if (!status_.ok() || finished_) {
    if (finished_) stats_.late_events += static_cast<int64_t>(events.size());
    return;
  }
  if (width_ == 0) {
    if (!events.empty()) {
      status_ = absl::FailedPreconditionError(
          "events came before the sensor size was known (set it in the options or SetSensor)");
    }
    return;
  }
  const uint32_t width = static_cast<uint32_t>(width_);
  const uint32_t height = static_cast<uint32_t>(height_);
  const size_t plane = plane_;
  const float cap = cap_;
  int64_t late = 0;
  int64_t outside = 0;
  int64_t count = cur_count_;
  float* frame = cur_;
  std::vector<uint32_t>* cells = cur_cells_;
  int64_t start = cur_start_;
  int64_t end = cur_end_;
  for (const CdEvent& e : events) {
    if (e.t_us >= end) [[unlikely]] {
      if (e.t_us > kMaxEventTimeUs || e.t_us < kMinEventTimeUs) {
        ++stats_.out_of_range_time;
        continue;
      }
      cur_count_ = count;
      if (!started_) {
        Start(FloorDiv(e.t_us, options_.frame_us) * options_.frame_us);
      } else {
        AdvanceFramesTo(e.t_us);
      }
      count = cur_count_;
      frame = cur_;
      cells = cur_cells_;
      start = cur_start_;
      end = cur_end_;
    }
    if (e.t_us < start) [[unlikely]] {
      ++late;
      continue;
    }
    if (e.x >= width || e.y >= height) [[unlikely]] {
      ++outside;
      continue;
    }
    const size_t at = (e.polarity != 0 ? plane : 0) + static_cast<size_t>(e.y) * width + e.x;
    float& cell = frame[at];
    if (cell == 0.0f) {
      if (cells->size() == cells->capacity()) [[unlikely]]
        GrowCells(*cells);
      cells->push_back(static_cast<uint32_t>(at));
    }
    cell = std::min(cell + 1.0f, cap);
    ++count;
  }
  cur_count_ = count;
  stats_.late_events += late;
  stats_.outside_sensor += outside;
}

void EventStacker::OnTriggers(std::span<const TriggerEvent> triggers) {
  stats_.triggers += static_cast<int64_t>(triggers.size());
}

void EventStacker::AdvanceTo(int64_t t_us) {
  t_us = std::min(t_us, kMaxEventTimeUs);
  if (!status_.ok() || finished_ || !started_ || t_us < cur_end_) return;
  AdvanceFramesTo(t_us);
}

void EventStacker::Finish() {
  if (finished_) return;
  finished_ = true;
  if (!status_.ok() || !started_) return;
  stats_.unfinished_events += cur_count_;
  cur_count_ = 0;
}

void EventStacker::AdvanceFramesTo(int64_t t_us) {
  // t_us and origin_ lie in [-2^62, 2^62]: the difference fits.
  const int64_t target = (t_us - origin_) / options_.frame_us;  // the frame holding t_us
  while (current_ < target) {
    // Once the frame in progress is empty and no stack still to come holds a frame with
    // events, every frame up to `target` is empty: skip them. Reached within J + 1 frames.
    if (quiet_ && cur_count_ == 0 && next_stack_ * options_.stride > last_nonempty_) {
      SkipQuietFramesTo(target);
      return;
    }
    CompleteFrame();
  }
}

void EventStacker::SkipQuietFramesTo(int64_t frame) {
  const int64_t J = options_.frames;
  const int64_t stride = options_.stride;
  stats_.frames += frame - current_;
  // Stacks whose last frame, k·stride + J - 1, is before `frame` are complete.
  if (frame >= J) {
    const int64_t last = (frame - J) / stride;
    if (last >= next_stack_) {
      QuietStacks run;
      run.first_index = next_stack_;
      run.last_index = last;
      run.start_t_us = origin_ + next_stack_ * stride * options_.frame_us;
      run.end_t_us = origin_ + (last * stride + J) * options_.frame_us;
      stats_.stacks += run.count();
      next_stack_ = last + 1;
      quiet_(run);
    }
  }
  // The frames kept for the next stack (fewer than J) and the new frame in progress are all
  // empty: lay them out from slot 0.
  const int64_t keep_from = std::min(next_stack_ * stride, frame);
  base_ = keep_from;
  current_ = frame;
  for (int64_t slot = 0; slot <= frame - keep_from; ++slot) ClearSlot(static_cast<size_t>(slot));
  cur_start_ = origin_ + frame * options_.frame_us;
  cur_end_ = cur_start_ + options_.frame_us;
  cur_count_ = 0;
  const size_t slot = static_cast<size_t>(current_ - base_);
  cur_ = Slot(slot);
  cur_cells_ = &slot_cells_[slot];
}

void EventStacker::ClearSlot(size_t slot) {
  if (slot_events_[slot] == 0) return;
  float* data = Slot(slot);
  std::vector<uint32_t>& cells = slot_cells_[slot];
  if (Sparse(cells)) {
    for (const uint32_t cell : cells) data[cell] = 0.0f;
  } else {
    std::memset(data, 0, frame_floats_ * sizeof(float));
  }
  cells.clear();
  slot_events_[slot] = 0;
}

int64_t EventStacker::cell_list_bytes() const {
  size_t cells = 0;
  for (const std::vector<uint32_t>& list : slot_cells_) cells += list.capacity();
  return static_cast<int64_t>(cells * sizeof(uint32_t));
}

void EventStacker::GrowCells(std::vector<uint32_t>& cells) const {
  cells.reserve(std::min(std::max<size_t>(2 * cells.capacity(), 64), frame_floats_));
}

void EventStacker::CopySlot(size_t from, size_t to) {
  ClearSlot(to);
  const std::vector<uint32_t>& cells = slot_cells_[from];
  const float* src = Slot(from);
  float* dst = Slot(to);
  if (Sparse(cells)) {
    for (const uint32_t cell : cells) dst[cell] = src[cell];
  } else {
    std::memcpy(dst, src, frame_floats_ * sizeof(float));
  }
  slot_cells_[to] = cells;
  slot_events_[to] = slot_events_[from];
}

void EventStacker::CompleteFrame() {
  const int64_t slot = current_ - base_;
  slot_events_[static_cast<size_t>(slot)] = cur_count_;
  if (cur_count_ > 0) last_nonempty_ = current_;
  stats_.counted += cur_count_;
  ++stats_.frames;
  if (current_ == next_stack_ * options_.stride + options_.frames - 1) EmitStack();

  ++current_;
  cur_start_ = cur_end_;
  cur_end_ = cur_start_ + options_.frame_us;
  cur_count_ = 0;
  if (current_ - base_ == capacity_) Compact();
  const size_t next = static_cast<size_t>(current_ - base_);
  ClearSlot(next);
  cur_ = Slot(next);
  cur_cells_ = &slot_cells_[next];
}

void EventStacker::EmitStack() {
  const int64_t first = next_stack_ * options_.stride;
  const size_t slot = static_cast<size_t>(first - base_);
  EventStack stack;
  stack.index = next_stack_;
  stack.start_t_us = origin_ + first * options_.frame_us;
  stack.end_t_us = stack.start_t_us + options_.frames * options_.frame_us;
  stack.frames = options_.frames;
  stack.height = height_;
  stack.width = width_;
  stack.frame_events =
      std::span<const int64_t>(slot_events_).subspan(slot, static_cast<size_t>(options_.frames));
  stack.frame_cells = std::span<const std::vector<uint32_t>>(slot_cells_)
                          .subspan(slot, static_cast<size_t>(options_.frames));
  for (int64_t n : stack.frame_events) stack.events += n;
  stack.data = buffer_.span().subspan(slot * frame_floats_,
                                      static_cast<size_t>(options_.frames) * frame_floats_);
  ++next_stack_;
  ++stats_.stacks;
  if (consumer_) consumer_(stack);
}

void EventStacker::Compact() {
  // Frames from the next stack's first on (at most J - 1 complete ones) move to the front; the
  // frame in progress (current_) then has a free slot after them.
  const int64_t keep_from = std::min(next_stack_ * options_.stride, current_);
  const size_t shift = static_cast<size_t>(keep_from - base_);
  const size_t kept = static_cast<size_t>(current_ - keep_from);
  for (size_t dst = 0; dst < kept; ++dst) {
    const size_t src = dst + shift;
    if (src == dst) continue;
    if (slot_events_[src] != 0) {
      CopySlot(src, dst);
    } else {
      ClearSlot(dst);
    }
  }
  base_ = keep_from;
}

}  // namespace neuropose::events
