// Event stacks (events/event_stack.h): counts per pixel, polarity and frame on hand-made events,
// stride, alignment, late events, empty frames, the end of the stream, batch-split invariance,
// and the real EVT 3.0 recording in ../shared/data/events.
#include "events/event_stack.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "events/event.h"
#include "events/event_decoder.h"
#include "events/event_file.h"
#include "gtest/gtest.h"
#include "tests/event_recordings.h"

namespace neuropose::events {
namespace {

// A stack copied out of the consumer call.
struct Recorded {
  int64_t index;
  int64_t start_t_us;
  int64_t end_t_us;
  int64_t events;
  int frames;
  int height;
  int width;
  std::vector<float> data;
  std::vector<int64_t> frame_events;

  float at(int j, int c, int y, int x) const {
    return data[((static_cast<size_t>(j) * 2 + static_cast<size_t>(c)) * height + y) * width + x];
  }
  float frame_sum(int j) const {
    const size_t n = 2 * static_cast<size_t>(height) * width;
    float sum = 0;
    for (size_t i = 0; i < n; ++i) sum += data[j * n + i];
    return sum;
  }
  bool operator==(const Recorded&) const = default;
};

struct StackRun {
  std::vector<Recorded> stacks;
  StackStats stats;
};

StackConsumer RecordInto(std::vector<Recorded>& out) {
  return [&out](const EventStack& s) {
    out.push_back({s.index, s.start_t_us, s.end_t_us, s.events, s.frames, s.height, s.width,
                   std::vector<float>(s.data.begin(), s.data.end()),
                   std::vector<int64_t>(s.frame_events.begin(), s.frame_events.end())});
  };
}

// Stacks `events` fed in batches of the sizes `next_size` returns, then Finish.
template <typename NextSize>
StackRun StackInPieces(const StackOptions& options, const std::vector<CdEvent>& events,
                       NextSize next_size) {
  StackRun run;
  EventStacker stacker(options, RecordInto(run.stacks));
  EXPECT_TRUE(stacker.status().ok()) << stacker.status();
  size_t at = 0;
  while (at < events.size()) {
    const size_t n = std::min<size_t>(next_size(), events.size() - at);
    stacker.OnEvents(std::span<const CdEvent>(events).subspan(at, n));
    at += n;
  }
  stacker.Finish();
  run.stats = stacker.stats();
  return run;
}

StackRun StackAll(const StackOptions& options, const std::vector<CdEvent>& events) {
  return StackInPieces(options, events, [&] { return std::max<size_t>(events.size(), 1); });
}

void ExpectSameStats(const StackStats& a, const StackStats& b) {
  EXPECT_EQ(a.events, b.events);
  EXPECT_EQ(a.counted, b.counted);
  EXPECT_EQ(a.late_events, b.late_events);
  EXPECT_EQ(a.outside_sensor, b.outside_sensor);
  EXPECT_EQ(a.unfinished_events, b.unfinished_events);
  EXPECT_EQ(a.frames, b.frames);
  EXPECT_EQ(a.stacks, b.stacks);
}

// Bit-identical stacks, not merely equal floats.
void ExpectIdentical(const std::vector<Recorded>& a, const std::vector<Recorded>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].index, b[i].index);
    EXPECT_EQ(a[i].start_t_us, b[i].start_t_us);
    EXPECT_EQ(a[i].end_t_us, b[i].end_t_us);
    EXPECT_EQ(a[i].frame_events, b[i].frame_events);
    ASSERT_EQ(a[i].data.size(), b[i].data.size());
    EXPECT_EQ(0, std::memcmp(a[i].data.data(), b[i].data.data(), a[i].data.size() * sizeof(float)))
        << "stack " << i;
  }
}

StackOptions Small(int frames = 3, int stride = 1) {
  return {.frame_us = 1000, .frames = frames, .stride = stride, .sensor = {4, 3}};
}

// Events at known pixels, polarities and frames: origin 5000 (first event at 5300), γ = 1 ms.
std::vector<CdEvent> KnownEvents() {
  return {
      {5300, 0, 0, 1},
      {5400, 0, 0, 1},
      {5999, 3, 2, 0},  // frame 0: ON (0,0) x2, OFF (3,2)
      {6000, 1, 1, 0},
      {6500, 1, 1, 0},
      {6700, 1, 1, 1},  // frame 1: OFF (1,1) x2, ON (1,1)
      // frame 2 is empty
      {8000, 2, 0, 1},  // frame 3: ON (2,0)
      {9100, 3, 1, 0},
      {9900, 0, 2, 1},   // frame 4: OFF (3,1), ON (0,2)
      {10000, 0, 0, 0},  // frame 5: in progress at Finish, discarded
  };
}

TEST(EventStackTest, CountsPerPixelPolarityAndFrame) {
  const StackRun run = StackAll(Small(), KnownEvents());
  // Frames 0..4 complete, stride 1, J = 3: stacks start at frames 0, 1, 2.
  ASSERT_EQ(run.stacks.size(), 3u);
  const Recorded& s0 = run.stacks[0];
  EXPECT_EQ(s0.index, 0);
  EXPECT_EQ(s0.start_t_us, 5000);
  EXPECT_EQ(s0.end_t_us, 8000);
  EXPECT_EQ(s0.frames, 3);
  EXPECT_EQ(s0.height, 3);
  EXPECT_EQ(s0.width, 4);
  EXPECT_EQ(s0.data.size(), 3u * 2 * 3 * 4);
  EXPECT_EQ(s0.frame_events, (std::vector<int64_t>{3, 3, 0}));
  EXPECT_EQ(s0.events, 6);
  EXPECT_EQ(s0.at(0, EventStack::kOn, 0, 0), 2.0f);
  EXPECT_EQ(s0.at(0, EventStack::kOff, 0, 0), 0.0f);
  EXPECT_EQ(s0.at(0, EventStack::kOff, 2, 3), 1.0f);
  EXPECT_EQ(s0.at(1, EventStack::kOff, 1, 1), 2.0f);
  EXPECT_EQ(s0.at(1, EventStack::kOn, 1, 1), 1.0f);
  EXPECT_EQ(s0.frame_sum(0), 3.0f);
  EXPECT_EQ(s0.frame_sum(1), 3.0f);
  EXPECT_EQ(s0.frame_sum(2), 0.0f);
  // The raw layout: [J][2][H][W], element ((j*2 + c)*H + y)*W + x.
  EXPECT_EQ(s0.data[((1 * 2 + 0) * 3 + 1) * 4 + 1], 2.0f);
  EXPECT_EQ(s0.data[((0 * 2 + 0) * 3 + 2) * 4 + 3], 1.0f);

  const Recorded& s2 = run.stacks[2];
  EXPECT_EQ(s2.start_t_us, 7000);
  EXPECT_EQ(s2.end_t_us, 10000);
  EXPECT_EQ(s2.frame_events, (std::vector<int64_t>{0, 1, 2}));
  EXPECT_EQ(s2.at(1, EventStack::kOn, 0, 2), 1.0f);
  EXPECT_EQ(s2.at(2, EventStack::kOff, 1, 3), 1.0f);
  EXPECT_EQ(s2.at(2, EventStack::kOn, 2, 0), 1.0f);
  // Sliding by one frame: stack 1's frames are stack 0's frames 1, 2 and stack 2's frame 1.
  const Recorded& s1 = run.stacks[1];
  const size_t frame = 2 * 3 * 4;
  EXPECT_TRUE(std::equal(s1.data.begin(), s1.data.begin() + 2 * frame, s0.data.begin() + frame));
  EXPECT_TRUE(std::equal(s1.data.begin() + frame, s1.data.end(), s2.data.begin()));

  EXPECT_EQ(run.stats.events, 10);
  EXPECT_EQ(run.stats.counted, 9);
  EXPECT_EQ(run.stats.unfinished_events, 1);
  EXPECT_EQ(run.stats.frames, 5);
  EXPECT_EQ(run.stats.stacks, 3);
  EXPECT_EQ(run.stats.late_events, 0);
}

TEST(EventStackTest, StrideJTilesTimeAndMatchesEveryJthStrideOneStack) {
  std::vector<CdEvent> events;
  std::mt19937 rng(3);
  for (int64_t t = 0; t < 40'000; t += 1 + static_cast<int64_t>(rng() % 50)) {
    events.push_back({t, static_cast<uint16_t>(rng() % 4), static_cast<uint16_t>(rng() % 3),
                      static_cast<uint8_t>(rng() & 1)});
  }
  const StackRun one = StackAll(Small(3, 1), events);
  const StackRun tiled = StackAll(Small(3, 3), events);
  const StackRun gapped = StackAll(Small(3, 5), events);
  // 39 complete frames (the one holding t 39'xxx is in progress at Finish).
  EXPECT_EQ(one.stats.frames, 39);
  ASSERT_EQ(one.stacks.size(), 37u);
  ASSERT_EQ(tiled.stacks.size(), 13u);
  ASSERT_EQ(gapped.stacks.size(), 8u);  // starts 0, 5, ..., 35
  for (size_t k = 0; k < tiled.stacks.size(); ++k) {
    EXPECT_EQ(tiled.stacks[k].index, static_cast<int64_t>(k));
    EXPECT_EQ(tiled.stacks[k].start_t_us, static_cast<int64_t>(k) * 3000);
    EXPECT_EQ(tiled.stacks[k].end_t_us, static_cast<int64_t>(k) * 3000 + 3000);
    EXPECT_EQ(tiled.stacks[k].data, one.stacks[3 * k].data);
    if (k > 0) {
      EXPECT_EQ(tiled.stacks[k].start_t_us, tiled.stacks[k - 1].end_t_us);
    }
  }
  for (size_t k = 0; k < gapped.stacks.size(); ++k) {
    EXPECT_EQ(gapped.stacks[k].start_t_us, static_cast<int64_t>(k) * 5000);
    EXPECT_EQ(gapped.stacks[k].data, one.stacks[5 * k].data);
    EXPECT_EQ(gapped.stacks[k].frame_events, one.stacks[5 * k].frame_events);
  }
  // Every event of a complete frame lands in exactly one tile (frames 0..38, tiles cover 0..38).
  int64_t tiled_events = 0;
  for (const Recorded& s : tiled.stacks) tiled_events += s.events;
  EXPECT_EQ(tiled_events, tiled.stats.counted);
}

// Random events over a 7 x 5 sensor: mostly in order, some late (older than a completed frame),
// some outside the sensor, quiet spells of many empty frames.
std::vector<CdEvent> RandomStream(uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<CdEvent> events;
  int64_t t = 123'456;
  for (int i = 0; i < 20'000; ++i) {
    const uint32_t r = rng() % 1000;
    if (r < 5) {
      t += 50'000 + rng() % 100'000;  // a quiet spell
    } else {
      t += rng() % 40;
    }
    int64_t te = t;
    if (r >= 990) te -= rng() % 5000;  // out of order, late or within the frame in progress
    events.push_back({te, static_cast<uint16_t>(rng() % (r % 97 == 0 ? 9 : 7)),
                      static_cast<uint16_t>(rng() % 5), static_cast<uint8_t>(rng() & 1)});
  }
  return events;
}

TEST(EventStackTest, AnyBatchSplitGivesBitIdenticalStacks) {
  const std::vector<CdEvent> events = RandomStream(11);
  for (int stride : {1, 2, 5, 7}) {
    StackOptions options{.frame_us = 2000, .frames = 5, .stride = stride, .sensor = {7, 5}};
    const StackRun whole = StackAll(options, events);
    ASSERT_GT(whole.stacks.size(), 100u);
    ASSERT_GT(whole.stats.late_events, 0);
    ASSERT_GT(whole.stats.outside_sensor, 0);
    const StackRun single = StackInPieces(options, events, [] { return size_t{1}; });
    ExpectIdentical(whole.stacks, single.stacks);
    ExpectSameStats(whole.stats, single.stats);
    std::mt19937 rng(static_cast<uint32_t>(stride));
    const StackRun random = StackInPieces(options, events, [&] { return size_t{rng() % 300}; });
    ExpectIdentical(whole.stacks, random.stacks);
    ExpectSameStats(whole.stats, random.stats);
    // Everything received is accounted for.
    EXPECT_EQ(whole.stats.events, whole.stats.counted + whole.stats.late_events +
                                      whole.stats.outside_sensor + whole.stats.unfinished_events);
  }
}

TEST(EventStackTest, LateEventsAreCountedAndDropped) {
  std::vector<Recorded> stacks;
  EventStacker stacker(Small(2), RecordInto(stacks));
  const std::vector<CdEvent> a = {{1500, 0, 0, 1}, {2200, 1, 0, 1}};  // frames 0 (1000) and 1
  stacker.OnEvents(a);
  // Within the frame in progress but out of order: counted. Older than it: late.
  const std::vector<CdEvent> b = {{2100, 2, 0, 1}, {1999, 3, 0, 1}, {900, 3, 0, 0}};
  stacker.OnEvents(b);
  EXPECT_EQ(stacker.stats().late_events, 2);
  stacker.AdvanceTo(3000);  // completes frame 1: stack 0 = frames 0, 1
  ASSERT_EQ(stacks.size(), 1u);
  EXPECT_EQ(stacks[0].start_t_us, 1000);
  EXPECT_EQ(stacks[0].frame_events, (std::vector<int64_t>{1, 2}));
  EXPECT_EQ(stacks[0].at(1, 1, 0, 2), 1.0f);
  EXPECT_EQ(stacks[0].at(1, 1, 0, 3), 0.0f);
  EXPECT_EQ(stacks[0].at(0, 0, 0, 3), 0.0f);
  // AdvanceTo is a promise: events before 3000 are now late.
  const std::vector<CdEvent> c = {{2999, 0, 0, 0}, {3000, 0, 0, 0}};
  stacker.OnEvents(c);
  EXPECT_EQ(stacker.stats().late_events, 3);
  stacker.Finish();
  EXPECT_EQ(stacker.stats().unfinished_events, 1);
  stacker.OnEvents(c);  // after Finish: late
  EXPECT_EQ(stacker.stats().late_events, 5);
  EXPECT_EQ(stacks.size(), 1u);
}

TEST(EventStackTest, EmptyFramesAdvanceTime) {
  std::vector<Recorded> stacks;
  EventStacker stacker(Small(2), RecordInto(stacks));
  const std::vector<CdEvent> events = {{500, 1, 1, 1}, {10'700, 2, 2, 0}};
  stacker.OnEvents(events);
  // Frames 0..9 complete (origin 0): 9 stacks, all but the first empty.
  ASSERT_EQ(stacks.size(), 9u);
  EXPECT_EQ(stacks[0].events, 1);
  for (size_t k = 1; k < stacks.size(); ++k) {
    EXPECT_EQ(stacks[k].start_t_us, static_cast<int64_t>(k) * 1000);
    EXPECT_EQ(stacks[k].events, 0);
    EXPECT_TRUE(std::all_of(stacks[k].data.begin(), stacks[k].data.end(),
                            [](float v) { return v == 0.0f; }))
        << "stack " << k;
  }
  stacker.AdvanceTo(12'000);  // frames 10, 11
  ASSERT_EQ(stacks.size(), 11u);
  EXPECT_EQ(stacks[10].start_t_us, 10'000);
  EXPECT_EQ(stacks[10].end_t_us, 12'000);
  EXPECT_EQ(stacks[10].at(0, 0, 2, 2), 1.0f);
  EXPECT_EQ(stacks[10].frame_events, (std::vector<int64_t>{1, 0}));
  stacker.Finish();
  EXPECT_EQ(stacker.stats().unfinished_events, 0);
}

TEST(EventStackTest, Alignment) {
  // Default: the first event's frame on the absolute grid, negative times included.
  for (const auto& [t, origin] : std::vector<std::pair<int64_t, int64_t>>{
           {0, 0}, {999, 0}, {1000, 1000}, {123'456, 123'000}, {-1, -1000}, {-1000, -1000}}) {
    EventStacker stacker(Small(1), nullptr);
    const std::vector<CdEvent> e = {{t, 0, 0, 0}};
    stacker.OnEvents(e);
    EXPECT_EQ(stacker.origin_us().value_or(-999), origin) << "t " << t;
  }
  // An explicit origin: frames from it; events before it are late.
  StackOptions options = Small(2);
  options.origin_us = 250;
  std::vector<Recorded> stacks;
  EventStacker stacker(options, RecordInto(stacks));
  EXPECT_EQ(stacker.origin_us().value_or(-999), 250);
  const std::vector<CdEvent> events = {
      {100, 0, 0, 1}, {250, 0, 0, 1}, {1249, 1, 0, 1}, {1250, 2, 0, 1}, {2250, 3, 0, 1}};
  stacker.OnEvents(events);
  EXPECT_EQ(stacker.stats().late_events, 1);
  ASSERT_EQ(stacks.size(), 1u);
  EXPECT_EQ(stacks[0].start_t_us, 250);
  EXPECT_EQ(stacks[0].end_t_us, 2250);
  EXPECT_EQ(stacks[0].frame_events, (std::vector<int64_t>{2, 1}));
}

TEST(EventStackTest, OptionalCapSaturatesCounts) {
  std::vector<CdEvent> events;
  for (int i = 0; i < 7; ++i) events.push_back({100 + i, 1, 2, 1});
  events.push_back({1000, 0, 0, 0});
  StackOptions options = Small(1);
  EXPECT_EQ(StackAll(options, events).stacks.at(0).at(0, 1, 2, 1), 7.0f);
  options.max_count = 3;
  const StackRun capped = StackAll(options, events);
  EXPECT_EQ(capped.stacks.at(0).at(0, 1, 2, 1), 3.0f);
  EXPECT_EQ(capped.stacks.at(0).events, 7);  // the events, not the capped sum
}

TEST(EventStackTest, SensorAndOptions) {
  // Unknown sensor: SetSensor before the first event, else an error and nothing is stacked.
  std::vector<Recorded> stacks;
  StackOptions options = Small();
  options.sensor = {};
  {
    EventStacker stacker(options, RecordInto(stacks));
    EXPECT_TRUE(stacker.status().ok());
    EXPECT_TRUE(stacker.SetSensor({4, 3}).ok());
    EXPECT_TRUE(stacker.SetSensor({4, 3}).ok());
    EXPECT_EQ(stacker.SetSensor({5, 3}).code(), absl::StatusCode::kFailedPrecondition);
    const std::vector<CdEvent> e = {{0, 3, 2, 1}, {5000, 0, 0, 0}};
    stacker.OnEvents(e);
    EXPECT_EQ(stacks.size(), 3u);
  }
  {
    EventStacker stacker(options, RecordInto(stacks));
    const std::vector<CdEvent> e = {{0, 3, 2, 1}};
    stacker.OnEvents(e);
    EXPECT_EQ(stacker.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_EQ(stacker.SetSensor({4, 3}).code(), absl::StatusCode::kFailedPrecondition);
  }
  EXPECT_EQ(ValidateStackOptions({.frame_us = 0}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ValidateStackOptions({.frames = 0}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ValidateStackOptions({.stride = 0}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ValidateStackOptions({.sensor = {4, 0}}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ValidateStackOptions({.max_count = -1}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(ValidateStackOptions({}).ok());
  EventStacker bad({.stride = 0, .sensor = {4, 3}}, RecordInto(stacks));
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
}

// With a quiet consumer, every stack with events is the same as without one, and the quiet
// runs cover exactly the empty stacks in between, for any stride and any gaps.
TEST(EventStackTest, QuietRunsStandForTheEmptyStacksExactly) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 40; ++trial) {
    const int frames = 1 + static_cast<int>(rng() % 4);
    const int stride = 1 + static_cast<int>(rng() % 6);
    std::vector<CdEvent> events;
    int64_t t = static_cast<int64_t>(rng() % 3000) - 1500;
    for (int i = 0; i < 60; ++i) {
      const uint32_t gap = rng() % 10;
      t += gap < 6 ? rng() % 900 : gap < 9 ? rng() % 9000 : rng() % 90'000;
      events.push_back({t, static_cast<uint16_t>(rng() % 4), static_cast<uint16_t>(rng() % 3),
                        static_cast<uint8_t>(rng() % 2)});
    }
    const StackOptions options = Small(frames, stride);
    const StackRun plain = StackAll(options, events);

    std::vector<Recorded> with_events;
    std::vector<QuietStacks> quiet;
    EventStacker stacker(options, RecordInto(with_events),
                         [&](const QuietStacks& run) { quiet.push_back(run); });
    for (const CdEvent& e : events) stacker.OnEvents(std::span(&e, 1));
    stacker.Finish();
    ExpectSameStats(stacker.stats(), plain.stats);

    // Expand the quiet runs and merge: the plain stacker's sequence, index by index.
    std::vector<Recorded> expected_events;
    std::vector<int64_t> expected_empty;
    for (const Recorded& r : plain.stacks) {
      (r.events > 0 ? expected_events.push_back(r) : expected_empty.push_back(r.index));
    }
    std::vector<int64_t> empty;
    for (const Recorded& r : with_events) {
      if (r.events == 0) empty.push_back(r.index);
    }
    for (const QuietStacks& run : quiet) {
      ASSERT_LE(run.first_index, run.last_index);
      EXPECT_EQ(run.start_t_us, *stacker.origin_us() + run.first_index * stride * 1000);
      EXPECT_EQ(run.end_t_us, *stacker.origin_us() + (run.last_index * stride + frames) * 1000);
      for (int64_t k = run.first_index; k <= run.last_index; ++k) empty.push_back(k);
    }
    std::sort(empty.begin(), empty.end());
    EXPECT_EQ(empty, expected_empty) << "trial " << trial;
    std::vector<Recorded> nonempty;
    for (const Recorded& r : with_events) {
      if (r.events > 0) nonempty.push_back(r);
    }
    ExpectIdentical(nonempty, expected_events);
  }
}

// A jump of 4.6e18 us is one quiet run, not 4.6e14 frames stepped one by one; times out of
// range are dropped and counted, and no stack time overflows.
TEST(EventStackTest, HugeTimeJumpsCostConstantWorkAndTimesStayInRange) {
  std::vector<Recorded> stacks;
  std::vector<QuietStacks> quiet;
  EventStacker stacker({.frame_us = 10'000, .frames = 5, .stride = 1, .sensor = {4, 3}},
                       RecordInto(stacks), [&](const QuietStacks& run) { quiet.push_back(run); });
  const std::vector<CdEvent> events = {{0, 1, 1, 1},
                                       {4'600'000'000'000'000'000, 2, 2, 0},
                                       {INT64_MAX, 0, 0, 1},
                                       {INT64_MIN, 0, 0, 1},
                                       {4'600'000'000'000'100'000, 3, 2, 1}};
  stacker.OnEvents(events);
  EXPECT_EQ(stacker.stats().out_of_range_time, 1);  // INT64_MAX; INT64_MIN is late
  EXPECT_EQ(stacker.stats().late_events, 1);
  // Frame F holds the event at 4.6e18: stacks 1..F-5 are one quiet run; F-4..F hold that
  // event; F+1..F+5 are the second quiet run before the last event's frame, F+10.
  constexpr int64_t F = 460'000'000'000'000;
  ASSERT_EQ(quiet.size(), 2u);
  EXPECT_EQ(quiet[0].first_index, 1);
  EXPECT_EQ(quiet[0].last_index, F - 5);
  EXPECT_EQ(quiet[0].end_t_us, F * 10'000);
  EXPECT_EQ(quiet[1].first_index, F + 1);
  EXPECT_EQ(quiet[1].last_index, F + 5);
  ASSERT_EQ(stacks.size(), 6u);
  EXPECT_EQ(stacks[0].index, 0);
  EXPECT_EQ(stacks[0].events, 1);
  for (size_t k = 1; k < stacks.size(); ++k) {
    EXPECT_EQ(stacks[k].index, F - 5 + static_cast<int64_t>(k));
    EXPECT_EQ(stacks[k].events, 1);
    EXPECT_EQ(stacks[k].end_t_us - stacks[k].start_t_us, 50'000);
  }
  // Far before the first event: dropped, and the stream still starts from a safe origin.
  EventStacker early({.sensor = {4, 3}}, nullptr, [](const QuietStacks&) {});
  const std::vector<CdEvent> far = {{INT64_MIN + 5, 0, 0, 1}, {kMinEventTimeUs, 1, 1, 1}};
  early.OnEvents(far);
  EXPECT_EQ(early.stats().out_of_range_time, 1);
  ASSERT_TRUE(early.origin_us().has_value());
  EXPECT_LE(*early.origin_us(), kMinEventTimeUs);
  EXPECT_GT(*early.origin_us(), kMinEventTimeUs - 10'000);
  early.AdvanceTo(INT64_MAX);
  EXPECT_GT(early.stats().frames, 0);
}

// Each stack lists its nonzero cells: exactly the cells with a count, once each.
TEST(EventStackTest, FrameCellsListExactlyTheNonzeroCells) {
  std::mt19937 rng(5);
  std::vector<CdEvent> events;
  for (int i = 0; i < 400; ++i) {
    events.push_back({i * 40, static_cast<uint16_t>(rng() % 4), static_cast<uint16_t>(rng() % 3),
                      static_cast<uint8_t>(rng() % 2)});
  }
  int checked = 0;
  EventStacker stacker(Small(3, 2), [&](const EventStack& s) {
    ASSERT_EQ(s.frame_cells.size(), 3u);
    for (int j = 0; j < s.frames; ++j) {
      std::vector<uint32_t> listed = s.frame_cells[static_cast<size_t>(j)];
      std::sort(listed.begin(), listed.end());
      std::vector<uint32_t> nonzero;
      const std::span<const float> f = s.frame(j);
      for (size_t c = 0; c < f.size(); ++c) {
        if (f[c] != 0.0f) nonzero.push_back(static_cast<uint32_t>(c));
      }
      EXPECT_EQ(listed, nonzero) << "stack " << s.index << " frame " << j;
    }
    ++checked;
  });
  stacker.OnEvents(events);
  EXPECT_GT(checked, 3);
}

// The process's resident memory, in bytes (VmRSS).
int64_t ResidentBytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atoll(line.c_str() + 6) * 1024;
  }
  return -1;
}

// A frame's cell list never grows past the frame's cells (doubling would take a list of a
// 346 x 260 frame to 262,144 entries, not 179,920), so MaxMemoryBytes bounds what a stream
// whose events cover the whole sensor holds, as the daemon's frame budgets assume.
TEST(EventStackTest, CellListsNeverOutgrowTheirFrame) {
  StackOptions options;
  options.frames = 2;
  options.sensor = {346, 260};
  EventStacker stacker(options, [](const EventStack&) {});
  std::vector<CdEvent> events;
  for (int64_t frame = 0; frame < 6; ++frame) {
    for (uint16_t y = 0; y < 260; ++y) {
      for (uint16_t x = 0; x < 346; ++x) {
        for (uint8_t polarity = 0; polarity < 2; ++polarity) {
          events.push_back({frame * options.frame_us + 1, x, y, polarity});
        }
      }
    }
  }
  stacker.OnEvents(events);
  EXPECT_EQ(EventStacker::MaxMemoryBytes(stacker.options()), int64_t{2} * 2 * 2 * 346 * 260 * 8);
  EXPECT_GT(stacker.cell_list_bytes(), 0);
  EXPECT_LE(stacker.cell_list_bytes(), EventStacker::MaxMemoryBytes(stacker.options()) / 2);
}

// A stream of a few events on a large sensor holds what they touch, not its frames' span: the
// stacker's 2·J frames of 2·H·W floats (here 2 x 5 x 2 x 2560 x 1440 x 4 B = 295 MB) are
// reserved, and only written pages take memory (issue 19: four streams of tiny chunks).
TEST(EventStackTest, MemoryFollowsTheEventsNotTheSensor) {
  if (ResidentBytes() < 0) GTEST_SKIP() << "no /proc/self/status";
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's calloc path is not what production maps";
#endif
  const int64_t before = ResidentBytes();
  int64_t stacks = 0;
  EventStacker stacker({.frame_us = 1000, .frames = 5, .stride = 1, .sensor = {2560, 1440}},
                       [&](const EventStack&) { ++stacks; });
  std::vector<CdEvent> events;
  for (int i = 0; i < 400; ++i) {
    events.push_back({i * 250, static_cast<uint16_t>(10 + i % 100), 20, 1});
  }
  stacker.OnEvents(events);
  const int64_t grown = ResidentBytes() - before;
  EXPECT_GT(stacks, 90);
  EXPECT_LT(grown, int64_t{16} << 20) << "resident memory grew by " << grown << " bytes";
}

TEST(EventStackTest, SizesFromHeadersAndFlagsAreBoundedBeforeAllocation) {
  // A header's 2^31 x 2^31 sensor, a 20000 x 20000 one, 1000 frames of 1280 x 720.
  EXPECT_EQ(ValidateStackSensor({1 << 30, 1 << 30}, 5).code(), absl::StatusCode::kInvalidArgument);
  const absl::Status big = ValidateStackSensor({20000, 20000}, 5);
  EXPECT_EQ(big.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(big.message().find("GiB"), std::string::npos) << big.message();
  EXPECT_EQ(ValidateStackOptions({.frames = 1000, .sensor = {1280, 720}}).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(ValidateStackOptions({.frames = 5, .sensor = {1280, 720}}).ok());
  EXPECT_EQ(ValidateStackOptions({.frame_us = kMaxFrameUs + 1}).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ValidateStackOptions({.stride = kMaxStride + 1}).code(),
            absl::StatusCode::kInvalidArgument);
  EventStacker stacker({.sensor = {}}, nullptr);
  EXPECT_EQ(stacker.SetSensor({1 << 20, 4}).code(), absl::StatusCode::kInvalidArgument);
}

using ::neuropose::test_support::RecordingPath;

TEST(EventStackTest, RealEvt3RecordingCountsEveryEventOfItsCompleteFrames) {
  const std::string path = RecordingPath("evt3_sample.raw");
  if (path.empty()) GTEST_SKIP() << "../shared/data/events/evt3_sample.raw is absent";
  absl::StatusOr<FileHeaderInfo> header = ReadFileHeader(path);
  ASSERT_TRUE(header.ok()) << header.status();
  ASSERT_TRUE(header->sensor.known());

  CollectingSink all;
  ASSERT_TRUE(DecodeFile(path, all).ok());
  ASSERT_FALSE(all.events.empty());

  // γ = 1 ms, J = 5, stride 1: every complete frame is the last frame of one stack, or one of
  // the first stack's first J - 1.
  const StackOptions options{.frame_us = 1000, .frames = 5, .stride = 1, .sensor = header->sensor};
  std::vector<double> frame_sums;
  int64_t stacks = 0;
  int64_t origin = 0;
  EventStacker stacker(options, [&](const EventStack& s) {
    if (stacks == 0) {
      origin = s.start_t_us;
      for (int j = 0; j + 1 < s.frames; ++j) {
        const std::span<const float> f = s.frame(j);
        frame_sums.push_back(std::accumulate(f.begin(), f.end(), 0.0));
      }
    }
    const std::span<const float> last = s.frame(s.frames - 1);
    frame_sums.push_back(std::accumulate(last.begin(), last.end(), 0.0));
    EXPECT_EQ(s.end_t_us - s.start_t_us, 5000);
    ++stacks;
  });
  ASSERT_TRUE(DecodeFile(path, stacker).ok());
  stacker.Finish();
  const StackStats& st = stacker.stats();
  ASSERT_GT(stacks, 0);
  EXPECT_EQ(static_cast<int64_t>(frame_sums.size()), st.frames);
  EXPECT_EQ(origin, all.events.front().t_us / 1000 * 1000);

  const int64_t span_end = origin + st.frames * options.frame_us;
  int64_t in_span = 0;
  for (const CdEvent& e : all.events) in_span += e.t_us >= origin && e.t_us < span_end;
  const double sum = std::accumulate(frame_sums.begin(), frame_sums.end(), 0.0);
  EXPECT_EQ(sum, static_cast<double>(in_span));
  EXPECT_EQ(st.counted, in_span);
  EXPECT_EQ(st.late_events, 0);
  EXPECT_EQ(st.outside_sensor, 0);
  EXPECT_EQ(st.events, static_cast<int64_t>(all.events.size()));
  EXPECT_EQ(st.counted + st.unfinished_events, st.events);
  std::printf(
      "evt3_sample: %lld events, origin %lld us, %lld complete 1 ms frames, %lld stacks, "
      "%lld events in them, %lld in the unfinished frame\n",
      static_cast<long long>(st.events), static_cast<long long>(origin),
      static_cast<long long>(st.frames), static_cast<long long>(stacks),
      static_cast<long long>(in_span), static_cast<long long>(st.unfinished_events));

  // The recording fed as a live stream, in small random byte pieces, gives identical stacks.
  std::ifstream in(path, std::ios::binary);
  std::string bytes(static_cast<size_t>(std::filesystem::file_size(path)), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  std::vector<Recorded> file_stacks;
  std::vector<Recorded> live_stacks;
  {
    EventStacker a(options, RecordInto(file_stacks));
    ASSERT_TRUE(DecodeFile(path, a).ok());
    a.Finish();
  }
  {
    EventStacker b(options, RecordInto(live_stacks));
    std::unique_ptr<EventDecoder> decoder = MakeDecoder(EventFormat::kEvt3);
    std::mt19937 rng(5);
    const auto* data = reinterpret_cast<const uint8_t*>(bytes.data());
    for (size_t at = 0; at < bytes.size();) {
      const size_t n = std::min<size_t>(1 + rng() % 700, bytes.size() - at);
      ASSERT_TRUE(decoder->Feed({data + at, n}, b).ok());
      at += n;
    }
    ASSERT_TRUE(decoder->Finish(b).ok());
    b.Finish();
  }
  ExpectIdentical(file_stacks, live_stacks);
}

}  // namespace
}  // namespace neuropose::events
