// Event-camera data: EVT 2.0 / EVT 3.0 / CSV decoders and encoders, on the real recordings
// in ../shared/data/events and on synthetic and broken streams.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "events/event.h"
#include "events/event_decoder.h"
#include "events/event_encoder.h"
#include "events/event_file.h"
#include "gtest/gtest.h"
#include "tests/event_recordings.h"
#include "tests/temp_path.h"

namespace neuropose::events {
namespace {

std::span<const uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

using ::neuropose::test_support::RecordingPath;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes(static_cast<size_t>(std::filesystem::file_size(path)), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return bytes;
}

struct Decoded {
  absl::Status status;
  CollectingSink sink;
  DecodeStats stats;
  SensorSize sensor;
};

// Decodes `bytes`, fed in pieces of the sizes `next_size` returns.
template <typename NextSize>
Decoded DecodeInPieces(EventFormat format, const std::string& bytes, NextSize next_size,
                       const DecoderOptions& options = {}) {
  Decoded result;
  std::unique_ptr<EventDecoder> decoder = MakeDecoder(format, options);
  size_t at = 0;
  while (at < bytes.size() && result.status.ok()) {
    const size_t n = std::min<size_t>(next_size(), bytes.size() - at);
    result.status = decoder->Feed(Bytes(bytes).subspan(at, n), result.sink);
    at += n;
  }
  if (result.status.ok()) result.status = decoder->Finish(result.sink);
  result.stats = decoder->stats();
  result.sensor = decoder->sensor();
  return result;
}

Decoded DecodeString(EventFormat format, const std::string& bytes,
                     const DecoderOptions& options = {}) {
  return DecodeInPieces(
      format, bytes, [&] { return std::max<size_t>(bytes.size(), 1); }, options);
}

void ExpectSameDecoding(const Decoded& a, const Decoded& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_TRUE(a.sink.events == b.sink.events);
  EXPECT_TRUE(a.sink.triggers == b.sink.triggers);
  EXPECT_EQ(a.stats.word_types, b.stats.word_types);
  EXPECT_EQ(a.stats.skipped, b.stats.skipped);
  EXPECT_EQ(a.stats.events, b.stats.events);
  EXPECT_EQ(a.stats.on_events, b.stats.on_events);
  EXPECT_EQ(a.stats.time_wraps, b.stats.time_wraps);
  EXPECT_EQ(a.stats.bytes, b.stats.bytes);
}

void ExpectChunkInvariance(EventFormat format, const std::string& bytes, bool byte_by_byte) {
  const Decoded whole = DecodeString(format, bytes);
  std::mt19937 rng(5);
  std::uniform_int_distribution<size_t> size(1, 70000);
  ExpectSameDecoding(whole, DecodeInPieces(format, bytes, [&] { return size(rng); }));
  std::uniform_int_distribution<size_t> small(1, 7);
  ExpectSameDecoding(whole, DecodeInPieces(format, bytes, [&] { return small(rng); }));
  if (byte_by_byte) ExpectSameDecoding(whole, DecodeInPieces(format, bytes, [] { return 1; }));
}

TEST(EventsRealFile, Evt3SampleMatchesTheReference) {
  const std::string path = RecordingPath("evt3_sample.raw");
  if (path.empty()) GTEST_SKIP() << "../shared/data/events/evt3_sample.raw is absent";
  CollectingSink sink;
  absl::StatusOr<DecodedFile> file = DecodeFile(path, sink);
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->format, EventFormat::kEvt3);
  EXPECT_EQ(file->sensor, (SensorSize{1280, 720}));
  ASSERT_NO_FATAL_FAILURE(test_support::ExpectEvt3SampleEvents(sink.events));
  EXPECT_EQ(file->stats.events, 219596);
  EXPECT_EQ(file->stats.on_events, 115532);
  // The TIME_HIGH wrap rule: time never goes back (a TIME_LOW-decrease rule would jump).
  for (size_t i = 1; i < sink.events.size(); ++i) {
    ASSERT_LE(sink.events[i - 1].t_us, sink.events[i].t_us) << "event " << i;
  }
  EXPECT_EQ(file->stats.first_t_us, sink.events.front().t_us);
  EXPECT_EQ(file->stats.last_t_us, sink.events.back().t_us);
  std::printf(
      "evt3_sample: %zu events, %zu triggers, t %lld..%lld us, wraps %lld, skipped %lld\n",
      sink.events.size(), sink.triggers.size(), static_cast<long long>(file->stats.first_t_us),
      static_cast<long long>(file->stats.last_t_us), static_cast<long long>(file->stats.time_wraps),
      static_cast<long long>(file->stats.skipped_total()));
}

TEST(EventsRealFile, Evt2SampleMatchesTheReference) {
  const std::string path = RecordingPath("evt2_sample.raw");
  if (path.empty()) GTEST_SKIP() << "../shared/data/events/evt2_sample.raw is absent";
  CollectingSink sink;
  absl::StatusOr<DecodedFile> file = DecodeFile(path, sink);
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->format, EventFormat::kEvt2);
  EXPECT_EQ(file->sensor, (SensorSize{640, 480}));
  EXPECT_EQ(sink.events.size(), 539481u);
  EXPECT_EQ(file->stats.skipped_total(), 0);
  int64_t sum_x = 0, sum_y = 0;
  for (const CdEvent& e : sink.events) {
    sum_x += e.x;
    sum_y += e.y;
  }
  std::printf(
      "evt2_sample: %zu events (ON %lld), sum x %lld, sum y %lld, %zu triggers, t %lld..%lld us\n",
      sink.events.size(), static_cast<long long>(file->stats.on_events),
      static_cast<long long>(sum_x), static_cast<long long>(sum_y), sink.triggers.size(),
      static_cast<long long>(file->stats.first_t_us),
      static_cast<long long>(file->stats.last_t_us));
}

TEST(EventsRealFile, ChunkSplitsDoNotChangeTheEvents) {
  for (const char* name : {"evt2_sample.raw", "evt3_sample.raw"}) {
    const std::string path = RecordingPath(name);
    if (path.empty()) GTEST_SKIP() << "../shared/data/events is absent";
    SCOPED_TRACE(name);
    const std::string bytes = ReadAll(path);
    const EventFormat format =
        std::string(name).find("evt2") == 0 ? EventFormat::kEvt2 : EventFormat::kEvt3;
    ExpectChunkInvariance(format, bytes, /*byte_by_byte=*/true);
  }
}

// A synthetic stream with every feature: both polarities, vectorizable runs, gaps, repeated
// times, triggers between events, and a time that passes `wrap_at` (twice).
struct Stream {
  std::vector<CdEvent> events;
  std::vector<TriggerEvent> triggers;
  // Interleaving: before events[trigger_before[i]] comes triggers[i].
  std::vector<size_t> trigger_before;
};

Stream SyntheticStream(int64_t start_us, int64_t wrap_at, int width, int height) {
  Stream stream;
  std::mt19937 rng(42);
  int64_t t = start_us;
  for (int i = 0; i < 6000; ++i) {
    const int kind = static_cast<int>(rng() % 4);
    const uint16_t y = static_cast<uint16_t>(rng() % height);
    const uint8_t p = static_cast<uint8_t>(rng() % 2);
    if (kind == 0) {  // a run along a row
      uint16_t x = static_cast<uint16_t>(rng() % (width - 40));
      const int n = 2 + static_cast<int>(rng() % 20);
      for (int k = 0; k < n && x < width; ++k) {
        stream.events.push_back({t, x, y, p});
        x = static_cast<uint16_t>(x + 1 + rng() % 3);
      }
    } else {
      stream.events.push_back({t, static_cast<uint16_t>(rng() % width), y, p});
    }
    if (rng() % 50 == 0) {
      stream.trigger_before.push_back(stream.events.size());
      stream.triggers.push_back(
          {t, static_cast<uint8_t>(rng() % 8), static_cast<uint8_t>(rng() % 2)});
    }
    t += static_cast<int64_t>(rng() % 200);
    if (i == 2000 || i == 4000) t += wrap_at;  // jump over whole wrap periods
    if (i == 3000) t += 5000;
  }
  return stream;
}

std::string Encode(EventFormat format, const Stream& stream, SensorSize sensor) {
  std::unique_ptr<EventEncoder> encoder = MakeEncoder(format, {.sensor = sensor});
  std::string out;
  size_t from = 0;
  for (size_t i = 0; i <= stream.triggers.size(); ++i) {
    const size_t to = i < stream.triggers.size() ? stream.trigger_before[i] : stream.events.size();
    EXPECT_TRUE(encoder->AddEvents(std::span(stream.events).subspan(from, to - from), out).ok());
    if (i < stream.triggers.size()) {
      EXPECT_TRUE(encoder->AddTriggers(std::span(stream.triggers).subspan(i, 1), out).ok());
    }
    from = to;
  }
  EXPECT_TRUE(encoder->Finish(out).ok());
  return out;
}

TEST(EventsRoundTrip, Evt3WithWrapsTriggersAndVectors) {
  const Stream stream = SyntheticStream((int64_t{1} << 24) - 1000, int64_t{1} << 24, 1280, 720);
  const std::string bytes = Encode(EventFormat::kEvt3, stream, {1280, 720});
  const Decoded decoded = DecodeString(EventFormat::kEvt3, bytes);
  ASSERT_TRUE(decoded.status.ok()) << decoded.status;
  EXPECT_TRUE(decoded.sink.events == stream.events);
  EXPECT_TRUE(decoded.sink.triggers == stream.triggers);
  EXPECT_EQ(decoded.sensor, (SensorSize{1280, 720}));
  EXPECT_GT(decoded.stats.word_types[0x4] + decoded.stats.word_types[0x5], 0);  // vectorized
  EXPECT_GE(decoded.stats.time_wraps, 2);
  EXPECT_EQ(decoded.stats.skipped_total(), 0);
  ExpectChunkInvariance(EventFormat::kEvt3, bytes, /*byte_by_byte=*/true);
}

// A TIME_HIGH that steps back by less than half its range is time going back, not a wrap:
// counting it as a wrap would move every later event hours (EVT 2.0) or seconds (EVT 3.0) on.
TEST(EventsRoundTrip, ShortTimeHighStepsBackAreNotWraps) {
  for (const EventFormat format : {EventFormat::kEvt2, EventFormat::kEvt3}) {
    SCOPED_TRACE(std::string(FormatName(format)));
    std::unique_ptr<EventEncoder> encoder = MakeEncoder(format, {.sensor = {64, 64}});
    std::string bytes;
    const std::vector<CdEvent> first = {{640'000, 3, 4, 1}};
    ASSERT_TRUE(encoder->AddEvents(first, bytes).ok());
    ASSERT_TRUE(encoder->Finish(bytes).ok());
    auto append = [&](uint32_t word, int size) {
      bytes.append(reinterpret_cast<char*>(&word), size);
    };
    if (format == EventFormat::kEvt2) {
      // TIME_HIGH 5000 (t = 320,000 us), then a CD ON event at x 7, y 8, low 0.
      append((0x8u << 28) | 5000u, 4);
      append((0x1u << 28) | (7u << 11) | 8u, 4);
    } else {
      // TIME_HIGH 78 (t = 319,488 us), TIME_LOW 0, Y 8, X POS ON 7.
      append((0x8u << 12) | 78u, 2);
      append((0x6u << 12) | 0u, 2);
      append((0x0u << 12) | 8u, 2);
      append((0x2u << 12) | (1u << 11) | 7u, 2);
    }
    const Decoded decoded = DecodeString(format, bytes);
    ASSERT_TRUE(decoded.status.ok()) << decoded.status;
    EXPECT_EQ(decoded.stats.time_wraps, 0);
    EXPECT_EQ(decoded.stats.time_steps_back, 1);
    ASSERT_EQ(decoded.sink.events.size(), 2u);
    EXPECT_LT(decoded.sink.events[1].t_us, decoded.sink.events[0].t_us);
    EXPECT_GT(decoded.sink.events[1].t_us, 300'000);
  }
}

TEST(EventsRoundTrip, Evt2WithWrapsAndTriggers) {
  const Stream stream = SyntheticStream((int64_t{1} << 34) - 3000, int64_t{1} << 34, 640, 480);
  const std::string bytes = Encode(EventFormat::kEvt2, stream, {640, 480});
  const Decoded decoded = DecodeString(EventFormat::kEvt2, bytes);
  ASSERT_TRUE(decoded.status.ok()) << decoded.status;
  EXPECT_TRUE(decoded.sink.events == stream.events);
  EXPECT_TRUE(decoded.sink.triggers == stream.triggers);
  EXPECT_GE(decoded.stats.time_wraps, 2);
  ExpectChunkInvariance(EventFormat::kEvt2, bytes, /*byte_by_byte=*/true);
}

TEST(EventsRoundTrip, Csv) {
  const Stream stream = SyntheticStream(123, 1 << 20, 1280, 720);
  std::unique_ptr<EventEncoder> encoder = MakeEncoder(EventFormat::kCsv);
  std::string out;
  ASSERT_TRUE(encoder->AddEvents(stream.events, out).ok());
  ASSERT_TRUE(encoder->AddTriggers(stream.triggers, out).ok());
  ASSERT_TRUE(encoder->Finish(out).ok());
  EXPECT_EQ(out.rfind("t,x,y,p\n", 0), 0u);
  EXPECT_EQ(encoder->dropped_triggers(), static_cast<int64_t>(stream.triggers.size()));
  const Decoded decoded = DecodeString(EventFormat::kCsv, out);
  ASSERT_TRUE(decoded.status.ok()) << decoded.status;
  EXPECT_TRUE(decoded.sink.events == stream.events);
  ExpectChunkInvariance(EventFormat::kCsv, out, /*byte_by_byte=*/true);
}

TEST(EventsRoundTrip, EncodersRejectWhatTheFormatCannotHold) {
  std::string out;
  const std::vector<CdEvent> outside = {{0, 700, 10, 1}};
  EXPECT_EQ(MakeEncoder(EventFormat::kEvt3, {.sensor = {640, 480}})->AddEvents(outside, out).code(),
            absl::StatusCode::kInvalidArgument);
  const std::vector<CdEvent> back = {{100000, 1, 1, 1}, {1000, 1, 1, 1}};
  EXPECT_EQ(MakeEncoder(EventFormat::kEvt2)->AddEvents(back, out).code(),
            absl::StatusCode::kInvalidArgument);
  const std::vector<TriggerEvent> trigger = {{0, 20, 1}};
  EXPECT_EQ(MakeEncoder(EventFormat::kEvt3)->AddTriggers(trigger, out).code(),
            absl::StatusCode::kInvalidArgument);
}

// RAW test streams: a header, then words.
std::string Evt2(std::initializer_list<uint32_t> words,
                 const std::string& header = "% evt 2.0\n% geometry 640x480\n% end\n") {
  std::string s = header;
  for (const uint32_t w : words) s.append(reinterpret_cast<const char*>(&w), 4);
  return s;
}

std::string Evt3(std::initializer_list<uint16_t> words,
                 const std::string& header = "% format EVT3;height=720;width=1280\n% end\n") {
  std::string s = header;
  for (const uint16_t w : words) s.append(reinterpret_cast<const char*>(&w), 2);
  return s;
}

uint32_t Cd2(uint32_t p, uint32_t lsb, uint32_t x, uint32_t y) {
  return (p << 28) | (lsb << 22) | (x << 11) | y;
}

TEST(EventsBadInput, EmptyInput) {
  EXPECT_EQ(DecodeString(EventFormat::kEvt2, "").status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeString(EventFormat::kEvt3, "").status.code(), absl::StatusCode::kInvalidArgument);
  const Decoded csv = DecodeString(EventFormat::kCsv, "");
  EXPECT_TRUE(csv.status.ok());
  EXPECT_TRUE(csv.sink.events.empty());
  // A header and no words: a valid, empty recording.
  const Decoded header_only = DecodeString(EventFormat::kEvt3, "% evt 3.0\n");
  EXPECT_TRUE(header_only.status.ok()) << header_only.status;
  EXPECT_EQ(header_only.stats.events, 0);
}

TEST(EventsBadInput, WrongOrMissingHeader) {
  const Decoded wrong = DecodeString(EventFormat::kEvt2, Evt3({0x8001}));
  EXPECT_EQ(wrong.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(wrong.status.message().find("EVT 3.0"), absl::string_view::npos) << wrong.status;
  const Decoded missing = DecodeString(EventFormat::kEvt3, Evt3({0x8001, 0x0001}, ""));
  EXPECT_EQ(missing.status.code(), absl::StatusCode::kInvalidArgument);
  const Decoded no_version = DecodeString(EventFormat::kEvt3, Evt3({0x8001}, "% date x\n% end\n"));
  EXPECT_EQ(no_version.status.code(), absl::StatusCode::kInvalidArgument);
  // The error stays: later calls report it again.
  std::unique_ptr<EventDecoder> decoder = MakeDecoder(EventFormat::kEvt2);
  CollectingSink sink;
  const std::string bytes = Evt3({0x8001});
  EXPECT_FALSE(decoder->Feed(Bytes(bytes), sink).ok());
  EXPECT_FALSE(decoder->Feed(Bytes(bytes), sink).ok());
  EXPECT_FALSE(decoder->Finish(sink).ok());
  // Without a header when told so: a bare word stream.
  const Decoded bare = DecodeString(EventFormat::kEvt3, Evt3({0x8001, 0x0005, 0x2007}, ""),
                                    {.expect_header = false});
  ASSERT_TRUE(bare.status.ok()) << bare.status;
  ASSERT_EQ(bare.sink.events.size(), 1u);
  EXPECT_EQ(bare.sink.events[0], (CdEvent{4096, 7, 5, 0}));
}

TEST(EventsBadInput, TruncatedWordAndHeader) {
  std::string bytes = Evt2({0x80000001, Cd2(1, 3, 10, 20)});
  const size_t whole = bytes.size();
  bytes += "\x01\x02";
  const Decoded truncated = DecodeString(EventFormat::kEvt2, bytes);
  EXPECT_EQ(truncated.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(truncated.status.message().find("offset " + std::to_string(whole)),
            absl::string_view::npos)
      << truncated.status;
  EXPECT_EQ(truncated.stats.trailing_bytes, 2);
  EXPECT_EQ(truncated.sink.events.size(), 1u);  // the whole words before it are kept
  const Decoded odd = DecodeString(EventFormat::kEvt3, Evt3({0x8001}) + "\x07");
  EXPECT_EQ(odd.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(odd.stats.trailing_bytes, 1);
  EXPECT_EQ(DecodeString(EventFormat::kEvt3, "% evt 3.0\n% geom").status.code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(DecodeString(EventFormat::kCsv, "t,x,y,p\n1,2,3,1\n4,5").status.code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(EventsBadInput, Evt2CountedSkips) {
  const Decoded d =
      DecodeString(EventFormat::kEvt2, Evt2({Cd2(1, 0, 1, 1),                // before any TIME_HIGH
                                             0x80000002, Cd2(0, 5, 10, 20),  // kept: t = 2 * 64 + 5
                                             Cd2(1, 1, 700, 20),             // x outside 640
                                             Cd2(1, 1, 10, 500),             // y outside 480
                                             0x30000000, 0x9FFFFFFF,         // reserved types
                                             0xE0000000, 0xF0000000,         // OTHERS, CONTINUED
                                             0xA0C00301}));  // trigger id 3 value 1, lsb 3
  ASSERT_TRUE(d.status.ok()) << d.status;
  ASSERT_EQ(d.sink.events.size(), 1u);
  EXPECT_EQ(d.sink.events[0], (CdEvent{133, 10, 20, 0}));
  ASSERT_EQ(d.sink.triggers.size(), 1u);
  EXPECT_EQ(d.sink.triggers[0], (TriggerEvent{131, 3, 1}));
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kEventBeforeTime), 1);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kOutsideSensor), 2);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kReservedType), 2);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kNotInterpreted), 2);
  EXPECT_EQ(d.stats.word_types[0x0], 1);
  EXPECT_EQ(d.stats.word_types[0x1], 3);
  EXPECT_EQ(d.stats.word_types[0x8], 1);
  EXPECT_EQ(d.stats.word_types[0xA], 1);
}

TEST(EventsBadInput, Evt3CountedSkipsAndVectors) {
  const Decoded d = DecodeString(EventFormat::kEvt3,
                                 Evt3({0x2005,                 // ADDR_X before time: skipped
                                       0x8002,        0x6010,  // t = 2 * 4096 + 16
                                       0x2006,                 // ADDR_X before any row: skipped
                                       0x4005,                 // VECT_12 before any base: 2 skipped
                                       0x0064,                 // y = 100
                                       0x3800 | 1270,          // base x 1270, ON
                                       0x4FFF,  // 12 events at 1270..1281: 10 kept, 2 outside
                                       0x5003,  // base now 1282: both outside
                                       0x3000 | 10,   0x5081,  // OFF at 10 and 17
                                       0x0800 | 719,           // y = 719 (system type bit set)
                                       0x2000 | 1279,          // kept
                                       0x0000 | 720,           // y = 720: outside
                                       0x2001,                 // outside
                                       0x1000,        0x9000, 0xB000,  // reserved
                                       0x7000,        0xE000, 0xF000,  // not interpreted
                                       0xA201}));                      // trigger id 2 value 1
  ASSERT_TRUE(d.status.ok()) << d.status;
  const int64_t t = 2 * 4096 + 16;
  std::vector<CdEvent> expected;
  for (uint16_t x = 1270; x < 1280; ++x) expected.push_back({t, x, 100, 1});
  expected.push_back({t, 10, 100, 0});
  expected.push_back({t, 17, 100, 0});
  expected.push_back({t, 1279, 719, 0});
  EXPECT_TRUE(d.sink.events == expected);
  EXPECT_EQ(d.stats.on_events, 10);
  ASSERT_EQ(d.sink.triggers.size(), 1u);
  EXPECT_EQ(d.sink.triggers[0], (TriggerEvent{t, 2, 1}));
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kEventBeforeTime), 1);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kEventWithoutRow), 1);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kVectorWithoutBase), 2);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kOutsideSensor), 5);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kReservedType), 3);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kNotInterpreted), 3);
}

TEST(EventsBadInput, Evt3TimeWrapsOnTimeHighOnly) {
  const Decoded d =
      DecodeString(EventFormat::kEvt3, Evt3({0x8FFF, 0x6FF0, 0x0001, 0x2001,  // t = 2^24 - 16
                                             0x6100, 0x2002,             // TIME_LOW back: no wrap
                                             0x8000, 0x6005, 0x2003,     // TIME_HIGH back: wrap
                                             0x8FFF, 0x8001, 0x2004}));  // again
  ASSERT_TRUE(d.status.ok()) << d.status;
  ASSERT_EQ(d.sink.events.size(), 4u);
  EXPECT_EQ(d.sink.events[0].t_us, (1 << 24) - 16);
  EXPECT_EQ(d.sink.events[1].t_us, 0xFFF * 4096 + 0x100);
  EXPECT_EQ(d.sink.events[2].t_us, (1 << 24) + 5);
  EXPECT_EQ(d.sink.events[3].t_us, (int64_t{2} << 24) + 4096 + 5);
  EXPECT_EQ(d.stats.time_wraps, 2);
}

TEST(EventsBadInput, CsvLines) {
  const Decoded ok = DecodeString(EventFormat::kCsv,
                                  "# comment\n t , x , y , p \r\n10, 1, 2, 1\n\n 11 3 4 0\n"
                                  "12;5;6;-1\n# end\n13,7,8,1");
  ASSERT_TRUE(ok.status.ok()) << ok.status;
  const std::vector<CdEvent> expected = {
      {10, 1, 2, 1}, {11, 3, 4, 0}, {12, 5, 6, 0}, {13, 7, 8, 1}};
  EXPECT_TRUE(ok.sink.events == expected);
  EXPECT_EQ(ok.stats.on_events, 2);
  const Decoded bad = DecodeString(EventFormat::kCsv, "t,x,y,p\n1,2,3,1\n1,2,x,1\n");
  EXPECT_EQ(bad.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status.message().find("line 3"), absl::string_view::npos) << bad.status;
  EXPECT_NE(bad.status.message().find("offset 16"), absl::string_view::npos) << bad.status;
  EXPECT_EQ(DecodeString(EventFormat::kCsv, "1,2,3,2\n").status.code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeString(EventFormat::kCsv, "1,2,3,1,5\n").status.code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeString(EventFormat::kCsv, std::string(5000, '1')).status.code(),
            absl::StatusCode::kInvalidArgument);
  const Decoded outside =
      DecodeString(EventFormat::kCsv, "1,700,3,1\n2,3,4,0\n", {.sensor = {640, 480}});
  ASSERT_TRUE(outside.status.ok());
  EXPECT_EQ(outside.sink.events.size(), 1u);
  EXPECT_EQ(outside.stats.skipped_for(SkipReason::kOutsideSensor), 1);
}

TEST(EventsBadInput, RandomWordsNeverCrash) {
  std::mt19937 rng(9);
  for (int round = 0; round < 50; ++round) {
    std::string garbage(1000 + rng() % 5000, '\0');
    for (char& c : garbage) c = static_cast<char>(rng());
    for (const EventFormat format : {EventFormat::kEvt2, EventFormat::kEvt3}) {
      const std::string header =
          format == EventFormat::kEvt2 ? "% evt 2.0\n% end\n" : "% evt 3.0\n% end\n";
      const Decoded d = DecodeString(format, header + garbage);
      for (const CdEvent& e : d.sink.events) {
        ASSERT_LT(e.x, 2048);
        ASSERT_LT(e.y, 2048);
        ASSERT_LE(e.polarity, 1);
      }
      EXPECT_EQ(d.stats.events, static_cast<int64_t>(d.sink.events.size()));
    }
    DecodeString(EventFormat::kCsv, garbage);
  }
}

TEST(EventsFiles, DetectFormat) {
  EXPECT_EQ(*DetectFormat("% evt 2.0\n", "a.raw"), EventFormat::kEvt2);
  EXPECT_EQ(*DetectFormat("% Date x\n% evt 3.0\n", "a"), EventFormat::kEvt3);
  EXPECT_EQ(*DetectFormat("% format EVT3;height=720;width=1280\n", "a.raw"), EventFormat::kEvt3);
  EXPECT_EQ(*DetectFormat("t,x,y,p\n", "a.CSV"), EventFormat::kCsv);
  EXPECT_EQ(*DetectFormat("1 2 3 4\n", "a.txt"), EventFormat::kCsv);
  EXPECT_EQ(DetectFormat("% evt 2.1\n", "a.raw").status().code(), absl::StatusCode::kUnimplemented);
  EXPECT_FALSE(DetectFormat("\x01\x02", "a.raw").ok());
  EXPECT_FALSE(DetectFormat("1,2,3,4", "a.bin").ok());
  EXPECT_EQ(DetectFileFormat("/nonexistent/x.raw").status().code(), absl::StatusCode::kNotFound);
}

TEST(EventsFiles, EncodingSinkConvertsTheRealFile) {
  const std::string path = RecordingPath("evt3_sample.raw");
  if (path.empty()) GTEST_SKIP() << "../shared/data/events/evt3_sample.raw is absent";
  CollectingSink original;
  ASSERT_TRUE(DecodeFile(path, original).ok());
  const std::string out = test_support::ProcessTempPath("events_test_convert") + ".raw";
  for (const EventFormat format : {EventFormat::kEvt2, EventFormat::kEvt3, EventFormat::kCsv}) {
    SCOPED_TRACE(std::string(FormatId(format)));
    {
      std::ofstream file(out, std::ios::binary);
      std::unique_ptr<EventEncoder> encoder = MakeEncoder(format, {.sensor = {1280, 720}});
      EncodingSink sink(*encoder, file);
      ASSERT_TRUE(DecodeFile(path, sink, {.chunk_bytes = 4096}).ok());
      ASSERT_TRUE(sink.Finish().ok()) << sink.status();
    }
    CollectingSink again;
    absl::StatusOr<DecodedFile> decoded =
        DecodeFile(out, again, {.decoder = {}, .chunk_bytes = 777});
    if (format == EventFormat::kCsv) {
      // A .raw name with CSV content: no RAW header, so no format.
      EXPECT_FALSE(decoded.ok());
      continue;
    }
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->format, format);
    EXPECT_TRUE(again.events == original.events);
  }
  std::filesystem::remove(out);
}

}  // namespace
}  // namespace neuropose::events
