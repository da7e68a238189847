// Decode throughput of the event formats, in events per second on one core, from an in-memory
// buffer: the real recordings in ../shared/data/events when present, else synthetic streams
// encoded by our own encoders; beside a memcpy of the same bytes (the memory-copy rate). AEDAT 4
// decoding, uncompressed, LZ4 and zstd, on a synthetic stream of 4 M events. And stack building
// (events/event_stack.h) in events per second: γ = 10 ms, J = 5, stride 1.
#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "events/event_decoder.h"
#include "events/event_encoder.h"
#include "events/event_stack.h"
#include "objects/object_catalog.h"

namespace neuropose::events {
namespace {

// Counts what it gets and touches each batch, as a consumer would.
class CountingSink : public EventSink {
 public:
  void OnEvents(std::span<const CdEvent> events) override {
    count += static_cast<int64_t>(events.size());
    benchmark::DoNotOptimize(events.data());
  }
  void OnTriggers(std::span<const TriggerEvent> triggers) override {
    count += static_cast<int64_t>(triggers.size());
  }
  int64_t count = 0;
};

std::string SharedData() { return objects::SharedDataDirectory(); }

std::string ReadFile(const std::string& path) {
  if (!std::filesystem::exists(path)) return "";
  std::ifstream in(path, std::ios::binary);
  std::string bytes(static_cast<size_t>(std::filesystem::file_size(path)), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return bytes;
}

// A 1280 x 720 stream of 2 M events: rows of neighbouring events (vectorizable) and scattered
// ones, 20 per microsecond.
std::vector<CdEvent> SyntheticEvents() {
  std::vector<CdEvent> events;
  std::mt19937 rng(1);
  int64_t t = 0;
  while (events.size() < 2'000'000) {
    const uint16_t y = static_cast<uint16_t>(rng() % 720);
    const uint8_t p = static_cast<uint8_t>(rng() & 1);
    uint16_t x = static_cast<uint16_t>(rng() % 1200);
    const int n = 1 + static_cast<int>(rng() % 8);
    for (int k = 0; k < n; ++k) {
      events.push_back({t, x, y, p});
      x = static_cast<uint16_t>(x + 1 + rng() % 2);
    }
    if (rng() % 20 == 0) ++t;
  }
  return events;
}

struct Input {
  std::string bytes;
  std::string source;
};

const Input& InputFor(EventFormat format) {
  static const Input* inputs = [] {
    auto* made = new Input[3];
    const std::string dir = SharedData() + "/events/";
    made[0] = {ReadFile(dir + "evt2_sample.raw"), "evt2_sample.raw"};
    made[1] = {ReadFile(dir + "evt3_sample.raw"), "evt3_sample.raw"};
    std::vector<CdEvent> events;
    if (!made[1].bytes.empty()) {
      // The CSV input: the real EVT 3.0 recording's events.
      CollectingSink collect;
      (void)MakeDecoder(EventFormat::kEvt3)
          ->DecodeAll(
              {reinterpret_cast<const uint8_t*>(made[1].bytes.data()), made[1].bytes.size()},
              collect);
      events = std::move(collect.events);
    }
    const bool synthetic = events.empty();
    if (synthetic) events = SyntheticEvents();
    for (int f = 0; f < 3; ++f) {
      if (!made[f].bytes.empty()) continue;
      std::unique_ptr<EventEncoder> encoder =
          MakeEncoder(static_cast<EventFormat>(f), {.sensor = {1280, 720}});
      (void)encoder->AddEvents(events, made[f].bytes);
      (void)encoder->Finish(made[f].bytes);
      made[f].source = synthetic ? "synthetic" : "evt3_sample.raw events";
    }
    return made;
  }();
  return inputs[static_cast<int>(format)];
}

// Decodes `bytes` once per iteration; sets events/s and bytes/s and returns the events decoded
// per pass (-1 after reporting a decode error).
int64_t DecodeRepeatedly(benchmark::State& state, EventFormat format, const std::string& input) {
  const std::span<const uint8_t> bytes(reinterpret_cast<const uint8_t*>(input.data()),
                                       input.size());
  int64_t events = 0;
  for (auto _ : state) {
    CountingSink sink;
    std::unique_ptr<EventDecoder> decoder = MakeDecoder(format);
    if (!decoder->DecodeAll(bytes, sink).ok()) {
      state.SkipWithError("decode failed");
      return -1;
    }
    events += sink.count;
  }
  state.counters["events_per_s"] =
      benchmark::Counter(static_cast<double>(events), benchmark::Counter::kIsRate);
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(bytes.size()));
  return state.iterations() > 0 ? events / static_cast<int64_t>(state.iterations()) : 0;
}

// memcpy of the same bytes, the bound on decoding them.
void CopyRepeatedly(benchmark::State& state, const std::string& input) {
  std::vector<char> copy(input.size());
  for (auto _ : state) {
    std::memcpy(copy.data(), input.data(), input.size());
    benchmark::DoNotOptimize(copy.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(input.size()));
}

void BM_Decode(benchmark::State& state, EventFormat format) {
  const Input& input = InputFor(format);
  if (DecodeRepeatedly(state, format, input.bytes) < 0) return;
  state.SetLabel(input.source);
}

void BM_Memcpy(benchmark::State& state, EventFormat format) {
  const Input& input = InputFor(format);
  CopyRepeatedly(state, input.bytes);
  state.SetLabel(input.source);
}

// AEDAT 4 files of 4 M synthetic events (the 2 M stream twice, the second after the first), as
// our encoder writes them (packets of 8192 events), one per compression.
const std::string& Aedat4Input(Aedat4Compression compression) {
  static const std::array<std::string, 5>* inputs = [] {
    auto* made = new std::array<std::string, 5>;
    std::vector<CdEvent> events = SyntheticEvents();
    const size_t half = events.size();
    const int64_t shift = events.back().t_us + 1;
    for (size_t i = 0; i < half; ++i) {
      CdEvent e = events[i];
      e.t_us += shift;
      events.push_back(e);
    }
    for (const Aedat4Compression c :
         {Aedat4Compression::kNone, Aedat4Compression::kLz4, Aedat4Compression::kZstd}) {
      std::string& bytes = (*made)[static_cast<int>(c)];
      std::unique_ptr<EventEncoder> encoder =
          MakeEncoder(EventFormat::kAedat4, {.sensor = {1280, 720}, .aedat4_compression = c});
      (void)encoder->AddEvents(events, bytes);
      (void)encoder->Finish(bytes);
    }
    return made;
  }();
  return (*inputs)[static_cast<int>(compression)];
}

void BM_DecodeAedat4(benchmark::State& state, Aedat4Compression compression) {
  const std::string& input = Aedat4Input(compression);
  const int64_t events = DecodeRepeatedly(state, EventFormat::kAedat4, input);
  if (events <= 0) return;
  state.counters["bytes_per_event"] =
      static_cast<double>(input.size()) / static_cast<double>(events);
  state.SetLabel("synthetic 4M events, 1280x720");
}

// The copy rate of the same AEDAT 4 bytes.
void BM_MemcpyAedat4(benchmark::State& state, Aedat4Compression compression) {
  CopyRepeatedly(state, Aedat4Input(compression));
}

// The stacking input: the real EVT 3.0 recording's events (8.8 ms, 25 M events/s) repeated 20
// times back to back, shifted in time, so that 10 ms frames complete and stacks are handed
// over (176 ms from the 10 ms grid point before the first event: 18 complete frames, 14
// stacks); else the synthetic stream (100 ms).
struct StackInput {
  std::vector<CdEvent> events;
  std::string source;
};

const StackInput& StackInputEvents() {
  static const StackInput* input = [] {
    auto* made = new StackInput;
    const std::string bytes = ReadFile(SharedData() + "/events/evt3_sample.raw");
    std::vector<CdEvent> recording;
    if (!bytes.empty()) {
      CollectingSink collect;
      (void)MakeDecoder(EventFormat::kEvt3)
          ->DecodeAll({reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()}, collect);
      recording = std::move(collect.events);
    }
    if (recording.empty()) {
      made->events = SyntheticEvents();
      made->source = "synthetic";
      return made;
    }
    const int64_t span = recording.back().t_us - recording.front().t_us + 1;
    for (int copy = 0; copy < 20; ++copy) {
      for (CdEvent e : recording) {
        e.t_us += copy * span;
        made->events.push_back(e);
      }
    }
    made->source = "evt3_sample.raw events x20";
    return made;
  }();
  return *input;
}

void BM_Stack(benchmark::State& state) {
  const StackInput& input = StackInputEvents();
  const StackOptions options{.frame_us = 10'000, .frames = 5, .stride = 1, .sensor = {1280, 720}};
  int64_t events = 0;
  int64_t stacks = 0;
  for (auto _ : state) {
    state.PauseTiming();  // the 74 MB frame buffer's allocation is once per stream
    auto stacker = std::make_unique<EventStacker>(options, [&](const EventStack& stack) {
      benchmark::DoNotOptimize(stack.data.data());
      ++stacks;
    });
    state.ResumeTiming();
    // In the decoders' batches of 8192.
    const std::span<const CdEvent> all(input.events);
    for (size_t at = 0; at < all.size(); at += 8192) {
      stacker->OnEvents(all.subspan(at, std::min<size_t>(8192, all.size() - at)));
    }
    stacker->Finish();
    events += static_cast<int64_t>(input.events.size());
    state.PauseTiming();
    stacker.reset();
    state.ResumeTiming();
  }
  state.counters["events_per_s"] =
      benchmark::Counter(static_cast<double>(events), benchmark::Counter::kIsRate);
  state.counters["stacks"] = static_cast<double>(stacks) / static_cast<double>(state.iterations());
  state.SetLabel(input.source);
}

BENCHMARK(BM_Stack)->Unit(benchmark::kMillisecond);

// Issue 19's time-jump chunk: two events 4.6e18 us apart on a FRESH-sized sensor. With quiet
// runs the jump costs the same whatever its size (before: one loop turn per 10 ms frame, for
// ever); the figure is the stacker's work for the chunk.
void BM_StackTimeJump(benchmark::State& state) {
  const StackOptions options{.frame_us = 10'000, .frames = 5, .stride = 1, .sensor = {1280, 720}};
  int64_t quiet = 0;
  for (auto _ : state) {
    state.PauseTiming();
    auto stacker = std::make_unique<EventStacker>(
        options, [](const EventStack& stack) { benchmark::DoNotOptimize(stack.data.data()); },
        [&](const QuietStacks& run) { quiet += run.count(); });
    const CdEvent jump[] = {{0, 1, 1, 1}, {state.range(0), 2, 2, 0}};
    state.ResumeTiming();
    stacker->OnEvents(jump);
    state.PauseTiming();
    stacker.reset();
    state.ResumeTiming();
  }
  state.counters["quiet_stacks"] =
      static_cast<double>(quiet) / static_cast<double>(state.iterations());
}
// Fixed iterations: each one allocates a 74 MB frame buffer outside the timing.
BENCHMARK(BM_StackTimeJump)
    ->Arg(1'000'000)
    ->Arg(4'600'000'000'000'000'000)
    ->Iterations(50)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Decode, evt2, EventFormat::kEvt2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Memcpy, evt2, EventFormat::kEvt2)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Decode, evt3, EventFormat::kEvt3)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Memcpy, evt3, EventFormat::kEvt3)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Decode, csv, EventFormat::kCsv)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Memcpy, csv, EventFormat::kCsv)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodeAedat4, none, Aedat4Compression::kNone)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_DecodeAedat4, lz4, Aedat4Compression::kLz4)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_DecodeAedat4, zstd, Aedat4Compression::kZstd)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_MemcpyAedat4, none, Aedat4Compression::kNone)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_MemcpyAedat4, lz4, Aedat4Compression::kLz4)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_MemcpyAedat4, zstd, Aedat4Compression::kZstd)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace neuropose::events

BENCHMARK_MAIN();
