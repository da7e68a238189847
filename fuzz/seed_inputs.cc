#include "fuzz/seed_inputs.h"

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <memory>
#include <span>

#include "events/aedat4_format.h"
#include "events/aedat4_generated.h"
#include "events/event_encoder.h"

namespace neuropose::fuzz {
namespace {

using events::CdEvent;
using events::EventFormat;
using events::SensorSize;
using events::TriggerEvent;

// A fixed-seed generator (the samples are the same on every machine).
class SampleRandom {
 public:
  explicit SampleRandom(uint64_t seed) : state_(seed) {}
  uint32_t Below(uint32_t n) {
    state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<uint32_t>(state_ >> 33) % n;
  }

 private:
  uint64_t state_;
};

struct Scene {
  std::vector<CdEvent> events;
  std::vector<TriggerEvent> triggers;  // each after the events up to its time
  SensorSize sensor;
};

Scene MakeScene(int kind, SensorSize sensor) {
  Scene scene;
  scene.sensor = sensor;
  const uint32_t width = sensor.known() ? static_cast<uint32_t>(sensor.width) : 2048;
  const uint32_t height = sensor.known() ? static_cast<uint32_t>(sensor.height) : 2048;
  SampleRandom random(static_cast<uint64_t>(kind) * 7919 + width);
  int64_t t = kind == 2 ? (int64_t{1} << 24) - 3000 : 1000;  // kind 2 crosses EVT 3.0's wrap
  for (int step = 0; step < 40; ++step) {
    const uint32_t y = random.Below(height);
    const uint8_t polarity = static_cast<uint8_t>(random.Below(2));
    if (kind == 0 || step % 3 == 0) {
      // A row of neighbours at one time: vectors in EVT 3.0.
      uint32_t x = random.Below(width);
      for (int i = 0; i < 20 && x < width; ++i) {
        scene.events.push_back({t, static_cast<uint16_t>(x), static_cast<uint16_t>(y), polarity});
        x += 1 + random.Below(3);
      }
    } else {
      scene.events.push_back(
          {t, static_cast<uint16_t>(random.Below(width)), static_cast<uint16_t>(y), polarity});
    }
    if (step % 7 == 3) {
      scene.triggers.push_back(
          {t, static_cast<uint8_t>(random.Below(16)), static_cast<uint8_t>(random.Below(2))});
    }
    t += random.Below(kind == 1 ? 9000 : 300);
  }
  return scene;
}

// The scene in `format`; triggers go between the events in time order.
std::string Encode(const Scene& scene, EventFormat format,
                   events::Aedat4Compression compression = events::Aedat4Compression::kLz4) {
  events::EncoderOptions options;
  options.sensor = scene.sensor;
  options.aedat4_compression = compression;
  const std::unique_ptr<events::EventEncoder> encoder = events::MakeEncoder(format, options);
  std::string out;
  size_t done = 0;
  for (const TriggerEvent& trigger : scene.triggers) {
    size_t end = done;
    while (end < scene.events.size() && scene.events[end].t_us <= trigger.t_us) ++end;
    if (!encoder->AddEvents(std::span<const CdEvent>(scene.events.data() + done, end - done), out)
             .ok() ||
        !encoder->AddTriggers(std::span<const TriggerEvent>(&trigger, 1), out).ok()) {
      return "";
    }
    done = end;
  }
  if (!encoder
           ->AddEvents(
               std::span<const CdEvent>(scene.events.data() + done, scene.events.size() - done),
               out)
           .ok() ||
      !encoder->Finish(out).ok()) {
    return "";
  }
  return out;
}

// An AEDAT 4 file by hand, uncompressed (easy to mutate): an event stream, a trigger stream
// with every trigger type, an IMU and a frame stream (skipped), events off the sensor and back
// in time, and a data table at the end.
std::string HandMadeAedat4() {
  namespace aedat4 = events::aedat4;
  namespace fb = events::aedat4::fb;
  const events::Aedat4Compression none = events::Aedat4Compression::kNone;
  const aedat4::InfoStreamSpec streams[] = {{.id = 0, .type = "EVTS", .size = {346, 260}},
                                            {.id = 1, .type = "TRIG"},
                                            {.id = 2, .type = "IMUS"},
                                            {.id = 3, .type = "FRME", .size = {346, 260}}};
  const std::string info = aedat4::InfoNodeXml(streams, none);
  aedat4::Compressor compressor;
  std::string packets;
  flatbuffers::FlatBufferBuilder builder;
  const std::vector<fb::Event> elements = {{100, 1, 2, true},  {100, 345, 259, false},
                                           {101, -1, 5, true}, {102, 346, 5, true},
                                           {99, 7, 7, false},  {103, 8, 8, true}};
  builder.FinishSizePrefixed(
      fb::CreateEventPacket(builder, builder.CreateVectorOfStructs(elements)), "EVTS");
  (void)compressor.AppendPacket(0, {builder.GetBufferPointer(), builder.GetSize()}, none, packets);
  builder.Clear();
  std::vector<flatbuffers::Offset<fb::Trigger>> triggers;
  for (int type = -1; type <= 10; ++type) {
    triggers.push_back(fb::CreateTrigger(builder, 100 + type, static_cast<fb::TriggerType>(type)));
  }
  builder.FinishSizePrefixed(fb::CreateTriggerPacket(builder, builder.CreateVector(triggers)),
                             "TRIG");
  (void)compressor.AppendPacket(1, {builder.GetBufferPointer(), builder.GetSize()}, none, packets);
  builder.Clear();
  std::vector<flatbuffers::Offset<fb::IMU>> imus = {fb::CreateIMU(builder, 104, 30.0f)};
  builder.FinishSizePrefixed(fb::CreateIMUPacket(builder, builder.CreateVector(imus)), "IMUS");
  (void)compressor.AppendPacket(2, {builder.GetBufferPointer(), builder.GetSize()}, none, packets);
  builder.Clear();
  const uint8_t pixels[4] = {1, 2, 3, 4};
  builder.FinishSizePrefixed(fb::CreateFrame(builder, 105, 105, 106, 105, 106, 0, 2, 2, 0, 0,
                                             builder.CreateVector(pixels, 4)),
                             "FRME");
  (void)compressor.AppendPacket(3, {builder.GetBufferPointer(), builder.GetSize()}, none, packets);
  const size_t header = aedat4::FileStart(none, info).size();
  builder.Clear();
  const fb::PacketHeader first(0, 0);
  const std::vector<flatbuffers::Offset<fb::FileDataDefinition>> entries = {
      fb::CreateFileDataDefinition(builder, static_cast<int64_t>(header), &first, 6, 99, 103)};
  builder.FinishSizePrefixed(fb::CreateFileDataTable(builder, builder.CreateVector(entries)),
                             "FTAB");
  const std::string table(reinterpret_cast<const char*>(builder.GetBufferPointer()),
                          builder.GetSize());
  return aedat4::FileStart(none, info, static_cast<int64_t>(header + packets.size())) + packets +
         table;
}

}  // namespace

std::vector<std::string> EncodedSamples(EventFormat format) {
  std::vector<std::string> samples;
  for (const SensorSize sensor : {SensorSize{}, SensorSize{640, 480}, SensorSize{1280, 720}}) {
    for (int kind = 0; kind < 3; ++kind) {
      std::string encoded = Encode(MakeScene(kind, sensor), format);
      if (!encoded.empty()) samples.push_back(std::move(encoded));
    }
  }
  switch (format) {
    case EventFormat::kEvt2: {
      // Hand-made words: a time going back within a TIME_HIGH, a TIME_HIGH wrap, a trigger,
      // OTHERS, a reserved type, an event before any TIME_HIGH; then a truncated word.
      std::string words = "% evt 2.0\n% format EVT2;height=480;width=640\n% end\n";
      for (const uint32_t word :
           {0x10000805u, 0x80000010u, 0x1FC00805u, 0x00400806u, 0x8FFFFFFFu, 0x80000001u,
            0xA0000101u, 0xE0000000u, 0x30000000u, 0x0FC7FFFFu}) {
        words.append(reinterpret_cast<const char*>(&word), 4);
      }
      samples.push_back(words);
      samples.push_back(words + "\x01\x02");
      break;
    }
    case EventFormat::kEvt3: {
      // Hand-made words: an event before any time and row, TIME_LOW before TIME_HIGH, a row,
      // single events, a vector base near the sensor's edge and both vector kinds, a TIME_LOW
      // going back, a TIME_HIGH wrap, a trigger, CONTINUED and reserved words.
      std::string words = "% evt 3.0\n% format EVT3;height=720;width=1280\n% end\n";
      for (const uint16_t word : {0x2005, 0x6123, 0x8001, 0x0010, 0x2805, 0x34F8, 0x4FFF, 0x50FF,
                                  0x6001, 0x8FFF, 0x8002, 0xA101, 0x7000, 0x9000, 0x02CF, 0x2006}) {
        words.append(reinterpret_cast<const char*>(&word), 2);
      }
      samples.push_back(words);
      samples.push_back(words + "\x01");
      break;
    }
    case EventFormat::kAedat4:
      // The scenes uncompressed and as zstd too (LZ4 above), and a file with every part.
      for (const events::Aedat4Compression compression :
           {events::Aedat4Compression::kNone, events::Aedat4Compression::kZstd}) {
        for (int kind = 0; kind < 3; ++kind) {
          std::string encoded = Encode(MakeScene(kind, {640, 480}), format, compression);
          if (!encoded.empty()) samples.push_back(std::move(encoded));
        }
      }
      samples.push_back(HandMadeAedat4());
      break;
    case EventFormat::kCsv:
      samples.push_back("# comment\n\n  t , x , y , p\n5 1 2 -1\n6\t3\t4\t1\r\n7;5;6;0\n8,9,10,1");
      samples.push_back("#\x02\x03 sensor from the fuzzer's options\n1,10,20,1\n2,40,40,0\n");
      samples.push_back("1,2,3\n");
      break;
  }
  return samples;
}

std::string FileHead(const std::string& path, size_t max_bytes) {
  std::ifstream file(path, std::ios::binary);
  std::string head;
  char buffer[1 << 16];
  while (file && head.size() < max_bytes) {
    file.read(buffer,
              static_cast<std::streamsize>(std::min(sizeof buffer, max_bytes - head.size())));
    head.append(buffer, static_cast<size_t>(file.gcount()));
  }
  return head;
}

}  // namespace neuropose::fuzz
