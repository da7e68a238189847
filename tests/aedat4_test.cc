// iniVation AEDAT 4: the reader and writer (events/aedat4_events.h) through the real LZ4, zstd
// and flatbuffers libraries, on synthetic streams, the real recordings converted, and files
// built by hand (other streams, trigger types, data tables, corrupt and truncated parts).
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "events/aedat4_events.h"
#include "events/aedat4_format.h"
#include "events/aedat4_generated.h"
#include "events/event.h"
#include "events/event_decoder.h"
#include "events/event_encoder.h"
#include "events/event_file.h"
#include "gtest/gtest.h"
#include "tests/event_recordings.h"
#include "tests/temp_path.h"

namespace neuropose::events {
namespace {

namespace fb = ::neuropose::events::aedat4::fb;
using ::neuropose::test_support::RecordingPath;

constexpr Aedat4Compression kAll[] = {Aedat4Compression::kNone, Aedat4Compression::kLz4,
                                      Aedat4Compression::kLz4High, Aedat4Compression::kZstd,
                                      Aedat4Compression::kZstdHigh};

std::span<const uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

// Everything received, with where each trigger came among the events.
class Recording : public EventSink {
 public:
  void OnEvents(std::span<const CdEvent> batch) override {
    events.insert(events.end(), batch.begin(), batch.end());
  }
  void OnTriggers(std::span<const TriggerEvent> batch) override {
    for (const TriggerEvent& t : batch) {
      triggers.push_back(t);
      trigger_at.push_back(events.size());
    }
  }
  std::vector<CdEvent> events;
  std::vector<TriggerEvent> triggers;
  std::vector<size_t> trigger_at;
};

struct Decoded {
  absl::Status status;
  Recording sink;
  DecodeStats stats;
  SensorSize sensor;
};

template <typename NextSize>
Decoded DecodeInPieces(const std::string& bytes, NextSize next_size,
                       const DecoderOptions& options = {}) {
  Decoded result;
  std::unique_ptr<EventDecoder> decoder = MakeDecoder(EventFormat::kAedat4, options);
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

Decoded Decode(const std::string& bytes, const DecoderOptions& options = {}) {
  return DecodeInPieces(
      bytes, [&] { return std::max<size_t>(bytes.size(), 1); }, options);
}

void ExpectSame(const Decoded& a, const Decoded& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_TRUE(a.sink.events == b.sink.events);
  EXPECT_TRUE(a.sink.triggers == b.sink.triggers);
  EXPECT_EQ(a.sink.trigger_at, b.sink.trigger_at);
  EXPECT_EQ(a.sensor, b.sensor);
  EXPECT_EQ(a.stats.bytes, b.stats.bytes);
  EXPECT_EQ(a.stats.header_bytes, b.stats.header_bytes);
  EXPECT_EQ(a.stats.events, b.stats.events);
  EXPECT_EQ(a.stats.on_events, b.stats.on_events);
  EXPECT_EQ(a.stats.triggers, b.stats.triggers);
  EXPECT_EQ(a.stats.skipped, b.stats.skipped);
  EXPECT_EQ(a.stats.trailing_bytes, b.stats.trailing_bytes);
}

void ExpectSplitInvariance(const std::string& bytes, bool byte_by_byte) {
  const Decoded whole = Decode(bytes);
  std::mt19937 rng(11);
  std::uniform_int_distribution<size_t> large(1, 70000);
  ExpectSame(whole, DecodeInPieces(bytes, [&] { return large(rng); }));
  std::uniform_int_distribution<size_t> small(1, 9);
  ExpectSame(whole, DecodeInPieces(bytes, [&] { return small(rng); }));
  if (byte_by_byte) ExpectSame(whole, DecodeInPieces(bytes, [] { return 1; }));
}

struct Stream {
  std::vector<CdEvent> events;
  std::vector<TriggerEvent> triggers;
  std::vector<size_t> trigger_at;  // triggers[i] comes before events[trigger_at[i]]
};

// Events in time order on a width x height sensor (both polarities, repeated times, runs long
// enough for several packets), with channel-0 triggers between them.
Stream SyntheticStream(int n, int width, int height, int64_t start_us = 1'600'000'000'000'000) {
  Stream stream;
  std::mt19937 rng(3);
  int64_t t = start_us;
  for (int i = 0; i < n; ++i) {
    stream.events.push_back({t, static_cast<uint16_t>(rng() % width),
                             static_cast<uint16_t>(rng() % height),
                             static_cast<uint8_t>(rng() % 2)});
    if (rng() % 300 == 0) {
      stream.trigger_at.push_back(stream.events.size());
      stream.triggers.push_back(
          {t + static_cast<int64_t>(rng() % 3), 0, static_cast<uint8_t>(rng() % 2)});
    }
    t += static_cast<int64_t>(rng() % 3);
  }
  return stream;
}

std::string Encode(const Stream& stream, const EncoderOptions& options) {
  std::unique_ptr<EventEncoder> encoder = MakeEncoder(EventFormat::kAedat4, options);
  std::string out;
  size_t from = 0;
  for (size_t i = 0; i <= stream.triggers.size(); ++i) {
    const size_t to = i < stream.triggers.size() ? stream.trigger_at[i] : stream.events.size();
    EXPECT_TRUE(encoder->AddEvents(std::span(stream.events).subspan(from, to - from), out).ok());
    if (i < stream.triggers.size()) {
      EXPECT_TRUE(encoder->AddTriggers(std::span(stream.triggers).subspan(i, 1), out).ok());
    }
    from = to;
  }
  EXPECT_TRUE(encoder->Finish(out).ok());
  return out;
}

struct PacketInfo {
  int64_t offset;
  int32_t stream;
  int32_t size;
};

// The packets of a well-formed file, read by hand.
std::vector<PacketInfo> Packets(const std::string& file) {
  std::vector<PacketInfo> packets;
  uint32_t header = 0;
  std::memcpy(&header, file.data() + aedat4::kVersionLine.size(), 4);
  size_t at = aedat4::kVersionLine.size() + 4 + header;
  while (at + 8 <= file.size()) {
    PacketInfo p{static_cast<int64_t>(at), 0, 0};
    std::memcpy(&p.stream, file.data() + at, 4);
    std::memcpy(&p.size, file.data() + at + 4, 4);
    packets.push_back(p);
    at += 8 + static_cast<size_t>(p.size);
  }
  return packets;
}

// Files by hand: the header, then packets of flatbuffers made with the generated builders.
std::string FileStart(Aedat4Compression compression, std::vector<aedat4::InfoStreamSpec> streams,
                      int64_t data_table_position = -1) {
  return aedat4::FileStart(compression, aedat4::InfoNodeXml(streams, compression),
                           data_table_position);
}

const std::vector<aedat4::InfoStreamSpec> kEventsAndTriggers = {
    {.id = 0, .type = "EVTS", .output_name = "events", .size = {640, 480}},
    {.id = 1, .type = "TRIG", .output_name = "triggers"}};

std::string PacketOf(int32_t stream, const flatbuffers::FlatBufferBuilder& builder,
                     Aedat4Compression compression) {
  aedat4::Compressor compressor;
  std::string out;
  EXPECT_TRUE(
      compressor
          .AppendPacket(stream, {builder.GetBufferPointer(), builder.GetSize()}, compression, out)
          .ok());
  return out;
}

struct RawEvent {
  int64_t t;
  int16_t x;
  int16_t y;
  bool on;
};

std::string EventsPacket(int32_t stream, const std::vector<RawEvent>& events,
                         Aedat4Compression compression = Aedat4Compression::kNone) {
  flatbuffers::FlatBufferBuilder builder;
  std::vector<fb::Event> elements;
  for (const RawEvent& e : events) elements.emplace_back(e.t, e.x, e.y, e.on);
  builder.FinishSizePrefixed(
      fb::CreateEventPacket(builder, builder.CreateVectorOfStructs(elements)), "EVTS");
  return PacketOf(stream, builder, compression);
}

std::string TriggersPacket(int32_t stream, const std::vector<std::pair<int64_t, int8_t>>& triggers,
                           Aedat4Compression compression = Aedat4Compression::kNone) {
  flatbuffers::FlatBufferBuilder builder;
  std::vector<flatbuffers::Offset<fb::Trigger>> offsets;
  for (const auto& [t, type] : triggers) {
    offsets.push_back(fb::CreateTrigger(builder, t, static_cast<fb::TriggerType>(type)));
  }
  builder.FinishSizePrefixed(fb::CreateTriggerPacket(builder, builder.CreateVector(offsets)),
                             "TRIG");
  return PacketOf(stream, builder, compression);
}

TEST(Aedat4RoundTrip, EveryCompressionGivesTheStreamBackExactly) {
  const Stream stream = SyntheticStream(30000, 346, 260);
  ASSERT_GT(stream.triggers.size(), 20u);
  for (const Aedat4Compression compression : kAll) {
    SCOPED_TRACE(std::string(aedat4::CompressionName(compression)));
    const std::string file =
        Encode(stream, {.sensor = {346, 260}, .aedat4_compression = compression});
    ASSERT_EQ(file.rfind("#!AER-DAT4.0\r\n", 0), 0u);
    const Decoded d = Decode(file);
    ASSERT_TRUE(d.status.ok()) << d.status;
    EXPECT_TRUE(d.sink.events == stream.events);
    EXPECT_TRUE(d.sink.triggers == stream.triggers);
    EXPECT_EQ(d.sink.trigger_at, stream.trigger_at);
    EXPECT_EQ(d.sensor, (SensorSize{346, 260}));
    EXPECT_EQ(d.stats.events, 30000);
    EXPECT_EQ(d.stats.triggers, static_cast<int64_t>(stream.triggers.size()));
    int64_t on = 0;
    for (const CdEvent& e : stream.events) on += e.polarity;
    EXPECT_EQ(d.stats.on_events, on);
    EXPECT_EQ(d.stats.first_t_us, stream.events.front().t_us);
    EXPECT_EQ(d.stats.last_t_us, stream.events.back().t_us);
    EXPECT_EQ(d.stats.skipped_total(), 0);
    EXPECT_EQ(d.stats.bytes, static_cast<int64_t>(file.size()));
    EXPECT_GT(d.stats.header_bytes, 18);
    EXPECT_EQ(d.stats.trailing_bytes, 0);
    if (compression != Aedat4Compression::kNone) {
      EXPECT_LT(file.size(), Encode(stream, {.sensor = {346, 260},
                                             .aedat4_compression = Aedat4Compression::kNone})
                                 .size());
    }
    ExpectSplitInvariance(file, /*byte_by_byte=*/true);
  }
}

TEST(Aedat4RoundTrip, PacketsAreBoundedAndKeepTheOrderOfEventsAndTriggers) {
  Stream stream = SyntheticStream(20000, 640, 480);
  stream.triggers.clear();
  stream.trigger_at.clear();
  const std::string file = Encode(stream, {.sensor = {640, 480}});
  const std::vector<PacketInfo> packets = Packets(file);
  ASSERT_EQ(packets.size(), 3u);  // 8192 + 8192 + 3616
  for (const PacketInfo& p : packets) EXPECT_EQ(p.stream, 0);
  // A trigger between events closes the event packet: events, trigger, events.
  Stream mixed;
  mixed.events = {{10, 1, 1, 1}, {11, 2, 2, 0}, {12, 3, 3, 1}};
  mixed.triggers = {{5, 0, 1}, {6, 0, 0}};  // each stream has its own time order
  mixed.trigger_at = {2, 2};
  const std::string small = Encode(mixed, {.sensor = {640, 480}});
  std::vector<int32_t> streams;
  for (const PacketInfo& p : Packets(small)) streams.push_back(p.stream);
  EXPECT_EQ(streams, (std::vector<int32_t>{0, 1, 0}));
  const Decoded d = Decode(small);
  ASSERT_TRUE(d.status.ok()) << d.status;
  EXPECT_TRUE(d.sink.events == mixed.events);
  EXPECT_TRUE(d.sink.triggers == mixed.triggers);
  EXPECT_EQ(d.sink.trigger_at, mixed.trigger_at);
}

TEST(Aedat4RoundTrip, TheHeaderIsWhatDvWrites) {
  const std::string file =
      Encode(SyntheticStream(10, 64, 48),
             {.sensor = {64, 48}, .aedat4_compression = Aedat4Compression::kZstd});
  uint32_t size = 0;
  std::memcpy(&size, file.data() + 14, 4);
  std::vector<uint64_t> aligned((4 + size + 7) / 8);  // flatbuffers reads aligned scalars
  std::memcpy(aligned.data(), file.data() + 14, 4 + size);
  const uint8_t* buffer = reinterpret_cast<const uint8_t*>(aligned.data());
  flatbuffers::Verifier verifier(buffer, 4 + size);
  ASSERT_TRUE(fb::VerifySizePrefixedIOHeaderBuffer(verifier));  // with the "IOHE" identifier
  const auto* header = flatbuffers::GetSizePrefixedRoot<fb::IOHeader>(buffer);
  EXPECT_EQ(header->compression(), fb::CompressionType::ZSTD);
  EXPECT_EQ(header->data_table_position(), -1);
  const flatbuffers::String* info = header->info_node();
  ASSERT_NE(info, nullptr);
  const std::string xml(info->c_str(), info->size());
  EXPECT_NE(xml.find("<attr key=\"typeIdentifier\" type=\"string\">EVTS</attr>"),
            std::string::npos);
  EXPECT_NE(xml.find("<attr key=\"sizeX\" type=\"int\">64</attr>"), std::string::npos);
  EXPECT_NE(xml.find("<attr key=\"sizeY\" type=\"int\">48</attr>"), std::string::npos);
  EXPECT_NE(xml.find("<attr key=\"compression\" type=\"string\">ZSTD</attr>"), std::string::npos);
  absl::StatusOr<std::vector<aedat4::InfoStream>> streams = aedat4::ParseInfoNode(xml);
  ASSERT_TRUE(streams.ok()) << streams.status();
  ASSERT_EQ(streams->size(), 2u);
  EXPECT_EQ((*streams)[0].type, "EVTS");
  EXPECT_EQ((*streams)[0].size_x, "64");
  EXPECT_EQ((*streams)[1].id, 1);
  EXPECT_EQ((*streams)[1].type, "TRIG");
}

// The real recordings, converted to AEDAT 4 and read back: the reference figures of
// ../shared/data/README.md, and every event as decoded from the RAW file.
TEST(Aedat4RealFile, Evt3SampleThroughAedat4MatchesTheReference) {
  const std::string path = RecordingPath("evt3_sample.raw");
  if (path.empty()) GTEST_SKIP() << "../shared/data/events/evt3_sample.raw is absent";
  Recording original;
  ASSERT_TRUE(DecodeFile(path, original).ok());
  const std::string out = test_support::ProcessTempPath("aedat4_test_evt3") + ".aedat4";
  for (const Aedat4Compression compression :
       {Aedat4Compression::kNone, Aedat4Compression::kLz4, Aedat4Compression::kZstd}) {
    SCOPED_TRACE(std::string(aedat4::CompressionName(compression)));
    {
      std::ofstream file(out, std::ios::binary | std::ios::trunc);
      std::unique_ptr<EventEncoder> encoder = MakeEncoder(
          EventFormat::kAedat4, {.sensor = {1280, 720}, .aedat4_compression = compression});
      EncodingSink sink(*encoder, file);
      ASSERT_TRUE(DecodeFile(path, sink).ok());
      ASSERT_TRUE(sink.Finish().ok()) << sink.status();
    }
    absl::StatusOr<FileHeaderInfo> header = ReadFileHeader(out);
    ASSERT_TRUE(header.ok()) << header.status();
    EXPECT_EQ(header->format, EventFormat::kAedat4);
    EXPECT_EQ(header->sensor, (SensorSize{1280, 720}));
    Recording again;
    absl::StatusOr<DecodedFile> decoded = DecodeFile(out, again, {.chunk_bytes = 777});
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->format, EventFormat::kAedat4);
    EXPECT_EQ(decoded->sensor, (SensorSize{1280, 720}));
    ASSERT_NO_FATAL_FAILURE(test_support::ExpectEvt3SampleEvents(again.events));
    EXPECT_EQ(decoded->stats.on_events, 115532);
    EXPECT_TRUE(again.events == original.events);
    EXPECT_TRUE(again.triggers == original.triggers);
    EXPECT_EQ(decoded->stats.skipped_total(), 0);
    std::printf("evt3_sample.raw -> AEDAT 4 %s: %lld bytes\n",
                std::string(aedat4::CompressionName(compression)).c_str(),
                static_cast<long long>(decoded->stats.bytes));
  }
  std::filesystem::remove(out);
}

TEST(Aedat4RealFile, Evt2SampleThroughAedat4) {
  const std::string path = RecordingPath("evt2_sample.raw");
  if (path.empty()) GTEST_SKIP() << "../shared/data/events/evt2_sample.raw is absent";
  Recording original;
  ASSERT_TRUE(DecodeFile(path, original).ok());
  std::unique_ptr<EventEncoder> encoder = MakeEncoder(EventFormat::kAedat4, {.sensor = {640, 480}});
  std::string file;
  ASSERT_TRUE(encoder->AddEvents(original.events, file).ok());
  ASSERT_TRUE(encoder->Finish(file).ok());
  const Decoded d = Decode(file);
  ASSERT_TRUE(d.status.ok()) << d.status;
  EXPECT_EQ(d.sink.events.size(), 539481u);
  EXPECT_TRUE(d.sink.events == original.events);
  ExpectSplitInvariance(file, /*byte_by_byte=*/false);
}

TEST(Aedat4BadInput, WrongMagicOrEmpty) {
  const Decoded empty = Decode("");
  EXPECT_EQ(empty.status.code(), absl::StatusCode::kInvalidArgument);
  const Decoded raw = Decode("% evt 3.0\n% end\n");
  EXPECT_EQ(raw.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(raw.status.message().find("not an AEDAT 4 file"), absl::string_view::npos);
  EXPECT_EQ(raw.stats.bytes, 1);  // it fails at the first wrong byte
  const Decoded v2 = Decode("#!AER-DAT2.0\r\n# header\r\n");
  EXPECT_EQ(v2.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(v2.status.message().find("not AEDAT 4.0"), absl::string_view::npos) << v2.status;
  // An IOHeader that is not a flatbuffer, or with an unknown compression.
  std::string garbage(aedat4::kVersionLine);
  garbage += std::string("\x10\x00\x00\x00", 4) + std::string(16, '\x7f');
  EXPECT_EQ(Decode(garbage).status.code(), absl::StatusCode::kInvalidArgument);
  flatbuffers::FlatBufferBuilder builder;
  builder.FinishSizePrefixed(fb::CreateIOHeaderDirect(builder, static_cast<fb::CompressionType>(9),
                                                      -1, "<dv><node name=\"outInfo\"/></dv>"));
  std::string unknown(aedat4::kVersionLine);
  unknown.append(reinterpret_cast<const char*>(builder.GetBufferPointer()), builder.GetSize());
  const Decoded compression = Decode(unknown);
  EXPECT_EQ(compression.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(compression.status.message().find("unknown compression 9"), absl::string_view::npos);
  // Without the optional "IOHE" identifier: accepted.
  builder.Clear();
  builder.FinishSizePrefixed(fb::CreateIOHeaderDirect(builder, fb::CompressionType::NONE, -1,
                                                      "<dv><node name=\"outInfo\"/></dv>"));
  std::string plain(aedat4::kVersionLine);
  plain.append(reinterpret_cast<const char*>(builder.GetBufferPointer()), builder.GetSize());
  EXPECT_TRUE(Decode(plain).status.ok());
  // An IOHeader declaring more than the limit: refused before reading (or allocating) it.
  std::string huge(aedat4::kVersionLine);
  huge += std::string("\xff\xff\xff\x7f", 4);
  EXPECT_EQ(Decode(huge).status.code(), absl::StatusCode::kInvalidArgument);
}

TEST(Aedat4BadInput, TruncatedHeaderPacketHeaderAndPacket) {
  const Stream stream = SyntheticStream(9000, 640, 480);
  const std::string file = Encode(stream, {.sensor = {640, 480}});
  const std::vector<PacketInfo> packets = Packets(file);
  ASSERT_GE(packets.size(), 2u);
  const size_t header_end = static_cast<size_t>(packets[0].offset);
  for (const size_t cut : {size_t{5}, size_t{14}, size_t{16}, size_t{18}, header_end - 1}) {
    const Decoded d = Decode(file.substr(0, cut));
    EXPECT_EQ(d.status.code(), absl::StatusCode::kDataLoss) << cut << ": " << d.status;
    EXPECT_NE(d.status.message().find("truncated AEDAT 4 header"), absl::string_view::npos);
    EXPECT_EQ(d.stats.trailing_bytes, static_cast<int64_t>(cut));
  }
  // Whole packets only: a valid file.
  const Decoded header_only = Decode(file.substr(0, header_end));
  EXPECT_TRUE(header_only.status.ok()) << header_only.status;
  EXPECT_EQ(header_only.sensor, (SensorSize{640, 480}));
  // A later packet longer than 100 bytes (the first few may be small trigger packets).
  const auto later = std::find_if(packets.begin() + 1, packets.end(),
                                  [](const PacketInfo& p) { return p.size > 200; });
  ASSERT_NE(later, packets.end());
  const size_t second = static_cast<size_t>(later->offset);
  const Decoded in_header = Decode(file.substr(0, second + 5));
  EXPECT_EQ(in_header.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(
      in_header.status.message().find("packet header at byte offset " + std::to_string(second)),
      absl::string_view::npos)
      << in_header.status;
  EXPECT_EQ(in_header.stats.trailing_bytes, 5);
  EXPECT_GT(in_header.sink.events.size(), 0u);  // the whole packets before it are kept
  const Decoded in_body = Decode(file.substr(0, second + 8 + 100));
  EXPECT_EQ(in_body.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(in_body.status.message().find("packet at byte offset " + std::to_string(second)),
            absl::string_view::npos)
      << in_body.status;
  EXPECT_EQ(in_body.stats.trailing_bytes, 108);
  EXPECT_TRUE(in_body.sink.events == in_header.sink.events);
}

TEST(Aedat4BadInput, CorruptFlatbufferAndWrongIdentifier) {
  const std::string file =
      Encode(SyntheticStream(100, 640, 480),
             {.sensor = {640, 480}, .aedat4_compression = Aedat4Compression::kNone});
  const PacketInfo first = Packets(file).front();
  const size_t payload = static_cast<size_t>(first.offset) + 8;
  std::string root = file;
  root[payload + 4] = '\x7f';  // the root table's offset points past the buffer
  root[payload + 5] = '\x7f';
  const Decoded d = Decode(root);
  EXPECT_EQ(d.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(d.status.message().find("byte offset " + std::to_string(first.offset)),
            absl::string_view::npos)
      << d.status;
  EXPECT_NE(d.status.message().find("not a valid size-prefixed EVTS"), absl::string_view::npos);
  std::string identifier = file;
  identifier.replace(payload + 8, 4, "FRME");
  const Decoded other = Decode(identifier);
  EXPECT_EQ(other.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(other.status.message().find("holds 'FRME'"), absl::string_view::npos) << other.status;
  std::string prefix = file;
  prefix[payload] = '\x01';  // the size prefix no longer matches the payload
  EXPECT_EQ(Decode(prefix).status.code(), absl::StatusCode::kDataLoss);
  // The same errors whatever the split.
  ExpectSplitInvariance(root, /*byte_by_byte=*/true);
}

TEST(Aedat4BadInput, PayloadsThatDoNotDecompress) {
  for (const Aedat4Compression compression : {Aedat4Compression::kLz4, Aedat4Compression::kZstd}) {
    SCOPED_TRACE(std::string(aedat4::CompressionName(compression)));
    const std::string file = Encode(SyntheticStream(2000, 640, 480),
                                    {.sensor = {640, 480}, .aedat4_compression = compression});
    const PacketInfo first = Packets(file).front();
    const size_t payload = static_cast<size_t>(first.offset) + 8;
    std::string garbage = file;
    for (size_t i = 0; i < static_cast<size_t>(first.size); ++i) {
      garbage[payload + i] = static_cast<char>(i * 37 + 11);
    }
    const Decoded d = Decode(garbage);
    EXPECT_EQ(d.status.code(), absl::StatusCode::kDataLoss);
    EXPECT_NE(d.status.message().find(compression == Aedat4Compression::kLz4 ? "LZ4" : "zstd"),
              absl::string_view::npos)
        << d.status;
    EXPECT_EQ(d.stats.events, 0);
    // A frame cut short (and the packet's size with it).
    std::string cut = file.substr(0, payload + static_cast<size_t>(first.size) / 2);
    const int32_t half = first.size / 2;
    std::memcpy(cut.data() + first.offset + 4, &half, 4);
    const Decoded short_frame = Decode(cut);
    EXPECT_EQ(short_frame.status.code(), absl::StatusCode::kDataLoss);
    EXPECT_NE(short_frame.status.message().find("truncated"), absl::string_view::npos)
        << short_frame.status;
    // Bytes after the frame.
    std::string after = file.substr(0, payload + static_cast<size_t>(first.size)) + "xyz";
    const int32_t longer = first.size + 3;
    std::memcpy(after.data() + first.offset + 4, &longer, 4);
    EXPECT_EQ(Decode(after).status.code(), absl::StatusCode::kDataLoss);
  }
}

TEST(Aedat4BadInput, SizesOutOfRange) {
  std::string file = FileStart(Aedat4Compression::kNone, kEventsAndTriggers);
  const size_t header_end = file.size();
  file += std::string("\x00\x00\x00\x00\xff\xff\xff\x7f", 8);  // stream 0, 2^31 - 1 bytes
  std::unique_ptr<EventDecoder> decoder = MakeDecoder(EventFormat::kAedat4);
  Recording sink;
  // Refused at the packet header, before its body would be read (or allocated).
  const absl::Status status = decoder->Feed(Bytes(file), sink);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("byte offset " + std::to_string(header_end)),
            absl::string_view::npos)
      << status;
  EXPECT_NE(status.message().find("MiB"), absl::string_view::npos);
  EXPECT_EQ(decoder->Finish(sink), status);  // the error stays
  std::string negative = FileStart(Aedat4Compression::kNone, kEventsAndTriggers);
  negative += std::string("\x00\x00\x00\x00\xfb\xff\xff\xff", 8);
  EXPECT_EQ(Decode(negative).status.code(), absl::StatusCode::kInvalidArgument);
  // A zstd frame that decompresses to more than the 64 MiB limit: refused at the limit.
  std::string bomb = FileStart(Aedat4Compression::kZstd, kEventsAndTriggers);
  aedat4::Compressor compressor;
  const std::vector<uint8_t> zeros(aedat4::kMaxPacketBytes + 4096, 0);
  ASSERT_TRUE(compressor.AppendPacket(0, zeros, Aedat4Compression::kZstd, bomb).ok());
  EXPECT_LT(bomb.size(), size_t{1} << 20);
  const Decoded d = Decode(bomb);
  EXPECT_EQ(d.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(d.status.message().find("decompresses to more than"), absl::string_view::npos)
      << d.status;
}

TEST(Aedat4BadInput, PacketOfAnUndeclaredStream) {
  const std::string file = FileStart(Aedat4Compression::kNone, kEventsAndTriggers) +
                           EventsPacket(0, {{5, 1, 1, true}}) + EventsPacket(7, {{6, 1, 1, true}});
  const Decoded d = Decode(file);
  EXPECT_EQ(d.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(d.status.message().find("(stream 7): a stream the infoNode does not declare"),
            absl::string_view::npos)
      << d.status;
  EXPECT_EQ(d.sink.events.size(), 1u);
}

TEST(Aedat4Decoding, EventsOffTheSensorOrBackInTimeAreCountedSkips) {
  const std::string file =
      FileStart(Aedat4Compression::kLz4, kEventsAndTriggers) +
      EventsPacket(0,
                   {{10, 5, 5, true},
                    {11, -1, 3, true},    // negative x
                    {12, 640, 3, false},  // x = width
                    {13, 3, 480, true},   // y = height
                    {14, 3, -7, false},   // negative y
                    {9, 1, 1, true},      // before the event at 10
                    {15, 639, 479, false}},
                   Aedat4Compression::kLz4) +
      EventsPacket(0, {{14, 2, 2, true}, {15, 3, 3, true}}, Aedat4Compression::kLz4);
  const Decoded d = Decode(file);
  ASSERT_TRUE(d.status.ok()) << d.status;
  const std::vector<CdEvent> expected = {{10, 5, 5, 1}, {15, 639, 479, 0}, {15, 3, 3, 1}};
  EXPECT_TRUE(d.sink.events == expected);
  EXPECT_EQ(d.stats.on_events, 2);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kOutsideSensor), 4);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kTimeBackwards), 2);
  // A smaller sensor from the options wins over the infoNode's.
  const Decoded small = Decode(file, {.sensor = {8, 8}});
  ASSERT_TRUE(small.status.ok()) << small.status;
  EXPECT_EQ(small.sensor, (SensorSize{8, 8}));
  const std::vector<CdEvent> on_small = {{10, 5, 5, 1}, {14, 2, 2, 1}, {15, 3, 3, 1}};
  EXPECT_TRUE(small.sink.events == on_small);
  EXPECT_EQ(small.stats.skipped_for(SkipReason::kOutsideSensor), 5);
  EXPECT_EQ(small.stats.skipped_for(SkipReason::kTimeBackwards), 1);
}

TEST(Aedat4Decoding, OtherStreamsAreSkippedAndCountedPerPacket) {
  const Aedat4Compression c = Aedat4Compression::kZstd;
  const std::string start =
      FileStart(c, {{.id = 0, .type = "EVTS", .size = {346, 260}},
                    {.id = 1, .type = "FRME", .size = {346, 260}},
                    {.id = 2, .type = "IMUS"},
                    {.id = 3, .type = "TRIG"},
                    {.id = 4, .type = "POSE"},
                    {.id = 5, .type = "EVTS", .size = {640, 480}}});  // a second camera
  flatbuffers::FlatBufferBuilder frame;
  const std::vector<uint8_t> pixels(346 * 260, 128);
  frame.FinishSizePrefixed(
      fb::CreateFrame(frame, 100, 90, 110, 95, 105, 0, 346, 260, 0, 0, frame.CreateVector(pixels)),
      "FRME");
  flatbuffers::FlatBufferBuilder imu;
  std::vector<flatbuffers::Offset<fb::IMU>> samples;
  for (int i = 0; i < 10; ++i) samples.push_back(fb::CreateIMU(imu, 100 + i, 25.0f, 0, 0, 1));
  imu.FinishSizePrefixed(fb::CreateIMUPacket(imu, imu.CreateVector(samples)), "IMUS");
  aedat4::Compressor compressor;
  std::string pose;  // a type this reader does not know, and bytes it need not understand
  const std::vector<uint8_t> unknown = {1, 2, 3, 4, 5};
  ASSERT_TRUE(compressor.AppendPacket(4, unknown, c, pose).ok());
  const std::string file = start + EventsPacket(0, {{100, 1, 2, true}}, c) + PacketOf(1, frame, c) +
                           PacketOf(2, imu, c) + EventsPacket(5, {{101, 600, 400, true}}, c) +
                           pose + EventsPacket(0, {{102, 3, 4, false}}, c) +
                           TriggersPacket(3, {{103, 1}}, c);
  const Decoded d = Decode(file);
  ASSERT_TRUE(d.status.ok()) << d.status;
  const std::vector<CdEvent> expected = {{100, 1, 2, 1}, {102, 3, 4, 0}};
  EXPECT_TRUE(d.sink.events == expected);
  EXPECT_TRUE(d.sink.triggers == (std::vector<TriggerEvent>{{103, 0, 1}}));
  EXPECT_EQ(d.sensor, (SensorSize{346, 260}));
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kOtherStream), 4);
  EXPECT_EQ(d.stats.skipped_total(), 4);
  ExpectSplitInvariance(file, /*byte_by_byte=*/true);
}

TEST(Aedat4Decoding, TriggerTypes) {
  const std::string file = FileStart(Aedat4Compression::kNone, kEventsAndTriggers) +
                           TriggersPacket(1, {{10, 1},  // external input rising: channel 0, value 1
                                              {11, 2},  // falling: value 0
                                              {12, 0},  // timestamp reset: not interpreted
                                              {13, 3},  // pulse
                                              {14, 6},  // APS frame start
                                              {15, 42},     // no such type
                                              {9, 1},       // back in time
                                              {16, -3}}) +  // no such type
                           EventsPacket(0, {{17, 1, 1, true}}) +
                           TriggersPacket(1, {{17, 2}});
  const Decoded d = Decode(file);
  ASSERT_TRUE(d.status.ok()) << d.status;
  EXPECT_TRUE(d.sink.triggers == (std::vector<TriggerEvent>{{10, 0, 1}, {11, 0, 0}, {17, 0, 0}}));
  EXPECT_EQ(d.sink.trigger_at, (std::vector<size_t>{0, 0, 1}));
  EXPECT_EQ(d.stats.triggers, 3);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kNotInterpreted), 3);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kReservedType), 2);
  EXPECT_EQ(d.stats.skipped_for(SkipReason::kTimeBackwards), 1);
}

TEST(Aedat4Decoding, TheDataTableIsSkipped) {
  const Aedat4Compression c = Aedat4Compression::kLz4;
  // The header's size does not depend on the position's value: write it twice.
  const std::string packets = EventsPacket(0, {{5, 1, 1, true}, {6, 2, 2, false}}, c) +
                              TriggersPacket(1, {{7, 1}}, c) +
                              EventsPacket(0, {{8, 3, 3, true}}, c);
  const size_t header = FileStart(c, kEventsAndTriggers, 0).size();
  const int64_t position = static_cast<int64_t>(header + packets.size());
  flatbuffers::FlatBufferBuilder table;
  std::vector<flatbuffers::Offset<fb::FileDataDefinition>> entries;
  for (const PacketInfo& p : Packets(FileStart(c, kEventsAndTriggers) + packets)) {
    const fb::PacketHeader packet_header(p.stream, p.size);
    entries.push_back(fb::CreateFileDataDefinition(table, p.offset, &packet_header, 1, 5, 8));
  }
  table.FinishSizePrefixed(fb::CreateFileDataTable(table, table.CreateVector(entries)), "FTAB");
  aedat4::Compressor compressor;
  std::string table_bytes;  // the table is compressed as the packets are, with no packet header
  ASSERT_TRUE(
      compressor.AppendPacket(0, {table.GetBufferPointer(), table.GetSize()}, c, table_bytes).ok());
  table_bytes.erase(0, 8);
  const std::string file = FileStart(c, kEventsAndTriggers, position) + packets + table_bytes;
  ASSERT_EQ(FileStart(c, kEventsAndTriggers, position).size(), header);
  const Decoded d = Decode(file);
  ASSERT_TRUE(d.status.ok()) << d.status;
  EXPECT_EQ(d.sink.events.size(), 3u);
  EXPECT_EQ(d.sink.triggers.size(), 1u);
  EXPECT_EQ(d.stats.bytes, static_cast<int64_t>(file.size()));
  EXPECT_EQ(d.stats.skipped_total(), 0);
  ExpectSplitInvariance(file, /*byte_by_byte=*/true);
  // Cut before its table, or with a missing table: truncated.
  const Decoded before = Decode(file.substr(0, static_cast<size_t>(position) - 3));
  EXPECT_EQ(before.status.code(), absl::StatusCode::kDataLoss);
  const Decoded missing = Decode(file.substr(0, static_cast<size_t>(position)));
  EXPECT_EQ(missing.status.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(missing.status.message().find("data table"), absl::string_view::npos) << missing.status;
  // A position inside a packet or inside the header.
  const Decoded inside = Decode(FileStart(c, kEventsAndTriggers, position - 5) + packets);
  EXPECT_EQ(inside.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(inside.status.message().find("dataTablePosition"), absl::string_view::npos);
  EXPECT_EQ(Decode(FileStart(c, kEventsAndTriggers, 20) + packets).status.code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(Aedat4Decoding, AnEventStreamWithoutASize) {
  const std::vector<aedat4::InfoStreamSpec> unsized = {{.id = 0, .type = "EVTS"}};
  const std::string file = FileStart(Aedat4Compression::kNone, unsized) + EventsPacket(0, {}) +
                           EventsPacket(0, {{5, 1, 1, true}});
  const Decoded d = Decode(file);
  EXPECT_EQ(d.status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(d.status.message().find("sizeX"), absl::string_view::npos) << d.status;
  const Decoded sized = Decode(file, {.sensor = {10, 10}});
  ASSERT_TRUE(sized.status.ok()) << sized.status;
  EXPECT_EQ(sized.sink.events.size(), 1u);
  // A size that is not a size.
  const std::string bad = aedat4::FileStart(
      Aedat4Compression::kNone,
      "<dv><node name=\"outInfo\"><node name=\"0\"><attr key=\"typeIdentifier\">EVTS</attr>"
      "<node name=\"info\"><attr key=\"sizeX\">0</attr><attr key=\"sizeY\">10</attr></node>"
      "</node></node></dv>");
  EXPECT_EQ(Decode(bad).status.code(), absl::StatusCode::kInvalidArgument);
}

TEST(Aedat4Decoding, InfoNodeXml) {
  absl::StatusOr<std::vector<aedat4::InfoStream>> streams = aedat4::ParseInfoNode(
      "<?xml version=\"1.0\"?>\n<!-- recorded by dv -->\n<dv version='2.0'>\n"
      " <node name=\"outInfo\" path=\"/mainloop/Recorder/outInfo/\">\n"
      "  <node name=\"3\"><attr key='typeIdentifier' type='string'> TRIG </attr></node>\n"
      "  <node name=\"0\"><attr key=\"typeIdentifier\" type=\"string\">EVTS</attr>\n"
      "   <attr key=\"typeDescription\" type=\"string\">a &lt;b&gt; &amp; c</attr>\n"
      "   <node name=\"info\"><attr key=\"sizeX\" type=\"int\">1280</attr>"
      "<attr key=\"sizeY\" type=\"int\">&#55;20</attr><attr key=\"source\"/></node></node>\n"
      "  <node name=\"9\"/>\n"
      " </node>\n <node name=\"info\"><attr key=\"sizeX\">1</attr></node>\n</dv>\n");
  ASSERT_TRUE(streams.ok()) << streams.status();
  ASSERT_EQ(streams->size(), 3u);
  EXPECT_EQ((*streams)[0].id, 3);
  EXPECT_EQ((*streams)[0].type, "TRIG");
  EXPECT_EQ((*streams)[1].id, 0);
  EXPECT_EQ((*streams)[1].size_x, "1280");
  EXPECT_EQ((*streams)[1].size_y, "720");
  EXPECT_EQ((*streams)[2].id, 9);
  EXPECT_EQ((*streams)[2].type, "");
  for (const char* bad : {"", "<dv>", "<dv></node>", "<dv><node name=\"outInfo\"></dv>",
                          "<dv><node name='x'/></dv>",  // no outInfo
                          "<dv><node name='outInfo'><node name='a'/></node></dv>",
                          "<dv><node name='outInfo'><node name='1'/><node name='1'/></node></dv>",
                          "<dv><node name='outInfo><node/></dv>", "<dv/><dv/>", "text"}) {
    EXPECT_EQ(aedat4::ParseInfoNode(bad).status().code(), absl::StatusCode::kInvalidArgument)
        << bad;
  }
}

TEST(Aedat4Encoder, RejectsWhatTheFormatCannotHold) {
  std::string out;
  const std::vector<CdEvent> one = {{0, 1, 1, 1}};
  EXPECT_EQ(MakeEncoder(EventFormat::kAedat4)->AddEvents(one, out).code(),
            absl::StatusCode::kInvalidArgument);  // no sensor size
  const std::vector<CdEvent> outside = {{0, 700, 10, 1}};
  EXPECT_EQ(
      MakeEncoder(EventFormat::kAedat4, {.sensor = {640, 480}})->AddEvents(outside, out).code(),
      absl::StatusCode::kInvalidArgument);
  const std::vector<CdEvent> polarity = {{0, 1, 1, 2}};
  EXPECT_EQ(
      MakeEncoder(EventFormat::kAedat4, {.sensor = {640, 480}})->AddEvents(polarity, out).code(),
      absl::StatusCode::kInvalidArgument);
  std::unique_ptr<EventEncoder> back = MakeEncoder(EventFormat::kAedat4, {.sensor = {640, 480}});
  const std::vector<CdEvent> later = {{100, 1, 1, 1}};
  const std::vector<CdEvent> earlier = {{99, 1, 1, 1}};
  EXPECT_TRUE(back->AddEvents(later, out).ok());
  EXPECT_EQ(back->AddEvents(earlier, out).code(), absl::StatusCode::kInvalidArgument);
  const std::vector<TriggerEvent> value = {{0, 0, 2}};
  EXPECT_EQ(MakeEncoder(EventFormat::kAedat4)->AddTriggers(value, out).code(),
            absl::StatusCode::kInvalidArgument);
  const std::vector<TriggerEvent> triggers = {{50, 0, 1}, {40, 0, 0}};
  EXPECT_EQ(MakeEncoder(EventFormat::kAedat4)->AddTriggers(triggers, out).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeEncoder(EventFormat::kAedat4, {.sensor = {40000, 10}})->Finish(out).code(),
            absl::StatusCode::kInvalidArgument);
  // Channels other than 0: left out and counted; a file without events needs no sensor.
  std::unique_ptr<EventEncoder> channels = MakeEncoder(EventFormat::kAedat4);
  std::string file;
  const std::vector<TriggerEvent> mixed = {{5, 3, 1}, {6, 0, 1}, {7, 1, 0}};
  ASSERT_TRUE(channels->AddTriggers(mixed, file).ok());
  ASSERT_TRUE(channels->Finish(file).ok());
  EXPECT_EQ(channels->dropped_triggers(), 2);
  const Decoded d = Decode(file);
  ASSERT_TRUE(d.status.ok()) << d.status;
  EXPECT_FALSE(d.sensor.known());
  EXPECT_TRUE(d.sink.triggers == (std::vector<TriggerEvent>{{6, 0, 1}}));
  // Nothing at all: a header and no packets.
  std::string nothing;
  ASSERT_TRUE(MakeEncoder(EventFormat::kAedat4, {.sensor = {4, 4}})->Finish(nothing).ok());
  const Decoded empty = Decode(nothing);
  ASSERT_TRUE(empty.status.ok()) << empty.status;
  EXPECT_EQ(empty.sensor, (SensorSize{4, 4}));
  EXPECT_EQ(empty.stats.header_bytes, empty.stats.bytes);
}

TEST(Aedat4Files, FormatNamesAndDetection) {
  EXPECT_EQ(*ParseFormatId("aedat4"), EventFormat::kAedat4);
  EXPECT_EQ(FormatId(EventFormat::kAedat4), "aedat4");
  EXPECT_EQ(FormatName(EventFormat::kAedat4), "iniVation AEDAT 4");
  EXPECT_EQ(WordTypeName(EventFormat::kAedat4, 1), "");
  EXPECT_EQ(SkipReasonName(SkipReason::kOtherStream), "other_stream");
  EXPECT_EQ(SkipReasonName(SkipReason::kTimeBackwards), "time_backwards");
  EXPECT_EQ(MakeDecoder(EventFormat::kAedat4)->format(), EventFormat::kAedat4);
  EXPECT_EQ(MakeEncoder(EventFormat::kAedat4)->format(), EventFormat::kAedat4);
  EXPECT_EQ(*DetectFormat("#!AER-DAT4.0\r\n\x10\x00", "a.bin"), EventFormat::kAedat4);
  EXPECT_EQ(*DetectFormat("#!AER-DAT4", "cut.bin"), EventFormat::kAedat4);
  EXPECT_EQ(*DetectFormat("", "empty.aedat4"), EventFormat::kAedat4);
  EXPECT_EQ(*DetectFormat("x", "a.AEDAT4"), EventFormat::kAedat4);
  EXPECT_EQ(DetectFormat("#!AER-DAT2.0\r\n", "old.aedat").status().code(),
            absl::StatusCode::kUnimplemented);
  EXPECT_EQ(DetectFormat("#!AER-DAT3.1\r\n", "a.aedat4").status().code(),
            absl::StatusCode::kUnimplemented);
  EXPECT_EQ(*DetectFormat("# a comment\n1,2,3,1\n", "a.csv"), EventFormat::kCsv);
  EXPECT_EQ(*FormatForOutputName("out/x.aedat4"), EventFormat::kAedat4);
}

}  // namespace
}  // namespace neuropose::events
