// Event stacks: the input tensor of a frame-stepped (spiking) network such as SPose, built from
// a CD event stream as it arrives.
//
// Time is cut into frames of γ µs (`frame_us`; the paper's γ = 10 ms). A frame counts, per pixel,
// the events of each polarity apart. J consecutive frames (`frames`; the paper's J = 5) make a
// stack covering δ = J·γ; stack k starts `stride` frames after stack k - 1 (stride 1: every frame
// begins a stack; stride J: stacks tile time without overlap; stride > J: gaps between stacks).
//
// Layout of a stack, fixed: float32, row-major [J][2][H][W]: frame j (0 = oldest), channel c
// (0 = OFF, polarity 0; 1 = ON, polarity 1), row y, column x; element
// ((j * 2 + c) * H + y) * W + x. Values are raw event counts (exact in float up to 2^24), or
// min(count, max_count) when a cap is set.
//
// Alignment: frame n covers [origin + n·γ, origin + (n + 1)·γ), start inclusive, end exclusive.
// The origin is `origin_us` when given, else floor(first event's t / γ)·γ (the first event's
// frame on the absolute γ grid, so the same recording always gives the same frames). Stack k
// covers frames [k·stride, k·stride + J): start_t_us = origin + k·stride·γ and end_t_us =
// start_t_us + J·γ (exclusive). Ground truth is keyed on end_t_us.
//
// Completion: a frame is complete once an event at or after its end arrives, or AdvanceTo()
// passes its end; frames without events are complete (empty) frames all the same, so time
// advances through quiet spells and a stack of empty frames is still handed over. A stack is
// handed to the consumer as soon as its last frame is complete.
//
// Quiet spells: with a QuietStacksConsumer, a run of consecutive stacks that hold no event is
// handed over as one QuietStacks (first and last index), and a jump in time costs O(J) work
// whatever its size (the empty frames are skipped arithmetically, not stepped). Without one,
// each empty stack is handed to the StackConsumer and a gap costs work linear in its frames:
// only for streams of bounded duration (the simulator, training). Finish() ends the stream and
// discards the frame in progress (only complete frames are ever stacked: a partial frame would
// look like a quiet scene); call AdvanceTo(end) first when the stream is known to reach `end`.
//
// Out of order: events within the frame in progress may come in any order. An event older than
// the frame in progress (its frame has already been completed, or it lies before an explicit
// origin: time went back) is dropped and counted in stats().late_events; an event outside the
// sensor is dropped and counted in stats().outside_sensor; an event outside kMinEventTimeUs..
// kMaxEventTimeUs (-73,000..146,000 years) is dropped and counted in stats().out_of_range_time,
// which keeps every frame and stack time, and every difference of two, below 2^63. Triggers are
// counted and otherwise ignored.
//
// State is per stream and events are taken one at a time, so any split of the same events into
// batches (a live stream in small pieces, a file in 1 MiB chunks) gives bit-identical stacks.
// Memory: 2·J frames of 2·H·W floats (J = 5 at 1280 x 720: 74 MB), reserved once, at most
// kMaxStackerBytes, of which only the pages events touch take memory (ZeroedFloats); plus, per
// frame, the list of its cells with a nonzero count (at most one entry per event), so that a sparse
// stack can be copied and cleared in time linear in its events rather than its pixels.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "events/event.h"
#include "events/zeroed_floats.h"

namespace neuropose::events {

// Events outside these times are dropped (see "Out of order").
inline constexpr int64_t kMinEventTimeUs = -(int64_t{1} << 61);
inline constexpr int64_t kMaxEventTimeUs = int64_t{1} << 62;
// Bounds that keep every time computation below 2^63 and a bad header or flag from asking for
// more memory than a machine has: γ at most an hour, the stride at most 2^20 frames, a sensor
// side at most 2^16 pixels, and the stacker's frame buffer at most 4 GiB.
inline constexpr int64_t kMaxFrameUs = int64_t{3'600'000'000};
inline constexpr int kMaxStride = 1 << 20;
inline constexpr int kMaxSensorSide = 1 << 16;
inline constexpr int64_t kMaxStackerBytes = int64_t{4} << 30;

struct StackOptions {
  int64_t frame_us = 10'000;  // γ, µs per frame, 1..kMaxFrameUs
  int frames = 5;             // J, frames per stack
  int stride = 1;             // frames from one stack's start to the next's, 1..kMaxStride
  // Unknown: set it with EventStacker::SetSensor (e.g. from the file header or the decoder's
  // sensor()) before the first event.
  SensorSize sensor;
  std::optional<int64_t> origin_us;  // the start of frame 0; unset: from the first event
  float max_count = 0;               // > 0: counts saturate at this value; 0: raw counts
};

// OK, or INVALID_ARGUMENT naming the bad option (with the limit it breaks).
absl::Status ValidateStackOptions(const StackOptions& options);
// OK, or INVALID_ARGUMENT when a side is not 1..kMaxSensorSide or the stacker's buffer for
// `frames` per stack would exceed kMaxStackerBytes.
absl::Status ValidateStackSensor(SensorSize sensor, int frames);

// One stack, valid only during the consumer's call (copy `data` to keep it).
struct EventStack {
  int64_t index = 0;       // k: 0 for the stack starting at the origin
  int64_t start_t_us = 0;  // inclusive
  int64_t end_t_us = 0;    // exclusive; start_t_us + J·γ
  int frames = 0;          // J
  int height = 0;
  int width = 0;
  int64_t events = 0;                     // events counted into the stack's frames
  std::span<const float> data;            // [J][2][H][W]
  std::span<const int64_t> frame_events;  // events per frame, J entries
  // Per frame (J entries), the cells of its [2][H][W] block with a nonzero count, each once, in
  // no particular order: a sparse stack is read in time linear in its events.
  std::span<const std::vector<uint32_t>> frame_cells;

  static constexpr int kChannels = 2;
  static constexpr int kOff = 0;
  static constexpr int kOn = 1;
  size_t plane_size() const { return static_cast<size_t>(height) * static_cast<size_t>(width); }
  size_t frame_size() const { return kChannels * plane_size(); }
  // Frame j's [2][H][W] block.
  std::span<const float> frame(int j) const {
    return data.subspan(static_cast<size_t>(j) * frame_size(), frame_size());
  }
  float at(int j, int channel, int y, int x) const {
    return data[(static_cast<size_t>(j) * kChannels + static_cast<size_t>(channel)) * plane_size() +
                static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)];
  }
};

struct StackStats {
  int64_t events = 0;             // CD events received
  int64_t counted = 0;            // of which counted into complete frames
  int64_t late_events = 0;        // dropped: older than the frame in progress
  int64_t out_of_range_time = 0;  // dropped: outside kMinEventTimeUs..kMaxEventTimeUs
  int64_t outside_sensor = 0;     // dropped: pixel outside the sensor
  int64_t unfinished_events = 0;  // in the frame in progress at Finish (discarded)
  int64_t frames = 0;             // complete frames
  int64_t stacks = 0;             // stacks handed to the consumer
  int64_t triggers = 0;           // trigger events received (ignored)
};

// A run of consecutive stacks without events: stacks first_index..last_index, covering
// [start_t_us, end_t_us) (the first one's start to the last one's end).
struct QuietStacks {
  int64_t first_index = 0;
  int64_t last_index = 0;
  int64_t start_t_us = 0;
  int64_t end_t_us = 0;
  int64_t count() const { return last_index - first_index + 1; }
};

using StackConsumer = std::function<void(const EventStack&)>;
using QuietStacksConsumer = std::function<void(const QuietStacks&)>;

class EventStacker : public EventSink {
 public:
  // Invalid options put the stacker in error (status()); it then ignores everything. With
  // `quiet`, runs of stacks without events go there as one call each (see "Quiet spells");
  // stacks with events go to `consumer`.
  EventStacker(const StackOptions& options, StackConsumer consumer,
               QuietStacksConsumer quiet = nullptr);

  void OnEvents(std::span<const CdEvent> events) override;
  void OnTriggers(std::span<const TriggerEvent> triggers) override;

  // The sensor, when the options leave it unknown; FAILED_PRECONDITION after the first event
  // or when already known with another size.
  absl::Status SetSensor(SensorSize sensor);
  // No event earlier than `t_us` will follow: completes (and stacks) every frame ending at or
  // before it. Does nothing before the stream has started (no event yet and no origin).
  void AdvanceTo(int64_t t_us);
  // The end of the stream: the frame in progress is discarded (its events counted in
  // stats().unfinished_events). Later events are dropped as late.
  void Finish();

  const StackOptions& options() const { return options_; }
  const StackStats& stats() const { return stats_; }
  // INVALID_ARGUMENT for bad options; FAILED_PRECONDITION when an event came before the sensor
  // size was known (the events are then dropped).
  const absl::Status& status() const { return status_; }
  // The origin (start of frame 0), once known.
  std::optional<int64_t> origin_us() const;
  // The most memory a stacker with these options (sensor known) can come to hold, whatever its
  // events: every page of its 2·J frames touched and their cell lists full (one 32-bit index per
  // cell; lists never grow past that). Its memory at a time is what its events touched.
  static int64_t MaxMemoryBytes(const StackOptions& options) {
    return int64_t{2} * options.frames * EventStack::kChannels * options.sensor.width *
           options.sensor.height * static_cast<int64_t>(sizeof(float) + sizeof(uint32_t));
  }
  // What its cell lists have allocated (at most half of MaxMemoryBytes(options())).
  int64_t cell_list_bytes() const;

 private:
  void Start(int64_t origin_us);
  // Completes the frame in progress and begins the next one.
  void CompleteFrame();
  // Completes frames until the frame in progress contains `t_us` (t_us >= its start).
  void AdvanceFramesTo(int64_t t_us);
  // With every frame still needed empty: completes frames up to (not including) `frame`
  // without stepping them, handing their stacks over as one QuietStacks.
  void SkipQuietFramesTo(int64_t frame);
  void EmitStack();
  // Makes room in the buffer for frame `current_` (dropping frames no later stack needs).
  void Compact();
  float* Slot(size_t slot) { return buffer_.data() + slot * frame_floats_; }
  // A frame with this few nonzero cells is cleared and copied cell by cell, else whole: past
  // 1/16 of the cells a memset or memcpy is faster than the scattered writes.
  bool Sparse(const std::vector<uint32_t>& cells) const {
    return cells.size() < frame_floats_ / 16;
  }
  // Zeroes a slot's frame (by its cell list when that is cheaper than a memset).
  void ClearSlot(size_t slot);
  void CopySlot(size_t from, size_t to);
  // Makes room for one more cell in a full list, never past a frame's cells (doubling would
  // give a list up to twice that).
  void GrowCells(std::vector<uint32_t>& cells) const;

  StackOptions options_;
  StackConsumer consumer_;
  QuietStacksConsumer quiet_;
  absl::Status status_;
  StackStats stats_;
  float cap_;  // +inf without a cap
  int width_ = 0;
  int height_ = 0;
  size_t plane_ = 0;  // H·W
  size_t frame_floats_ = 0;
  int capacity_ = 0;  // frames in the buffer

  bool started_ = false;
  bool finished_ = false;
  int64_t origin_ = 0;
  int64_t current_ = 0;          // index of the frame in progress
  int64_t base_ = 0;             // frame index held in slot 0
  int64_t next_stack_ = 0;       // index of the next stack to hand over
  int64_t cur_start_ = 0;        // the frame in progress: [cur_start_, cur_end_)
  int64_t cur_end_ = INT64_MIN;  // before the start: every event takes the slow path
  int64_t cur_count_ = 0;
  int64_t last_nonempty_ = -1;                     // the latest complete frame that had events
  float* cur_ = nullptr;                           // the frame in progress's [2][H][W] block
  std::vector<uint32_t>* cur_cells_ = nullptr;     // its nonzero cells
  ZeroedFloats buffer_;                            // capacity_ frames
  std::vector<int64_t> slot_events_;               // events per slot (0: the slot is all zeros)
  std::vector<std::vector<uint32_t>> slot_cells_;  // nonzero cells per slot
};

}  // namespace neuropose::events
