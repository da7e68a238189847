// fuzz_replay_test [FILE...]: runs the four fuzzers' checks (built with
// NEUROPOSE_FUZZ_REPLAY, so without libFuzzer and with any compiler) on generated inputs:
// our encoders' samples and every truncation of them, random bytes and random text from a
// fixed seed (also behind a valid AEDAT 4 header, as a packet), and the first bytes of the real
// recordings in $NEUROPOSE_SHARED_DATA/events
// when they are there. With FILE arguments (e.g. a crash file from libFuzzer) it runs those
// instead. A broken invariant aborts (the test fails); 0 otherwise.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "events/aedat4_format.h"
#include "fuzz/fuzz_checks.h"
#include "fuzz/seed_inputs.h"

int FuzzEvt2(const uint8_t* data, size_t size);
int FuzzEvt3(const uint8_t* data, size_t size);
int FuzzCsv(const uint8_t* data, size_t size);
int FuzzAedat4(const uint8_t* data, size_t size);

namespace {

using neuropose::events::EventFormat;

void RunAll(const std::string& input) {
  const auto* data = reinterpret_cast<const uint8_t*>(input.data());
  FuzzEvt2(data, input.size());
  FuzzEvt3(data, input.size());
  FuzzCsv(data, input.size());
  FuzzAedat4(data, input.size());
}

class ReplayRandom {
 public:
  uint32_t Below(uint32_t n) {
    state_ ^= state_ << 13;
    state_ ^= state_ >> 7;
    state_ ^= state_ << 17;
    return static_cast<uint32_t>(state_ >> 32) % n;
  }

 private:
  uint64_t state_ = 0x2545F4914F6CDD1Dull;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1) {
    for (int i = 1; i < argc; ++i) {
      const std::string input = neuropose::fuzz::FileHead(argv[i], size_t{1} << 30);
      RunAll(input);
      std::printf("%s: ok (%zu bytes)\n", argv[i], input.size());
    }
    return 0;
  }
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::string> inputs = {""};
  for (const EventFormat format :
       {EventFormat::kEvt2, EventFormat::kEvt3, EventFormat::kCsv, EventFormat::kAedat4}) {
    for (const std::string& sample : neuropose::fuzz::EncodedSamples(format)) {
      // The sample and its truncations (about 40 of each).
      const size_t step = sample.size() / 40 + 1;
      for (size_t n = 0; n < sample.size(); n += step) inputs.push_back(sample.substr(0, n));
      inputs.push_back(sample);
      // Its words without the header: a bare stream.
      const size_t body = sample.find("% end\n");
      if (body != std::string::npos) inputs.push_back(sample.substr(body + 6));
    }
  }
  ReplayRandom random;
  // An AEDAT 4 header (events on 640 x 480, triggers), uncompressed and LZ4.
  namespace aedat4 = neuropose::events::aedat4;
  const aedat4::InfoStreamSpec streams[] = {{.id = 0, .type = "EVTS", .size = {640, 480}},
                                            {.id = 1, .type = "TRIG"}};
  const neuropose::events::Aedat4Compression kinds[] = {neuropose::events::Aedat4Compression::kNone,
                                                        neuropose::events::Aedat4Compression::kLz4};
  const std::string text_alphabet = "0123456789,; \t\n\r-#%evtx";
  for (int i = 0; i < 300; ++i) {
    std::string bytes(random.Below(2048), '\0');
    const bool text = i % 3 == 2;
    for (char& c : bytes) {
      c = text ? text_alphabet[random.Below(static_cast<uint32_t>(text_alphabet.size()))]
               : static_cast<char>(random.Below(256));
    }
    if (i % 3 == 0) bytes.insert(0, i % 2 == 0 ? "% evt 2.0\n% end\n" : "% evt 3.0\n% end\n");
    if (i % 3 == 1 && i % 2 == 1) {
      // As the payload of a packet of stream 0 or 1 after a valid header.
      const auto kind = kinds[(i / 6) % 2];
      const int32_t stream = (i / 12) % 2;
      const int32_t bytes_size = static_cast<int32_t>(bytes.size());
      std::string packet(8, '\0');
      std::memcpy(packet.data(), &stream, 4);
      std::memcpy(packet.data() + 4, &bytes_size, 4);
      bytes.insert(0, aedat4::FileStart(kind, aedat4::InfoNodeXml(streams, kind)) + packet);
    }
    inputs.push_back(std::move(bytes));
  }
  int real = 0;
  if (const char* shared = std::getenv("NEUROPOSE_SHARED_DATA"); shared != nullptr) {
    for (const char* name : {"evt2_sample.raw", "evt3_sample.raw"}) {
      const std::string head =
          neuropose::fuzz::FileHead(std::string(shared) + "/events/" + name, 64 << 10);
      if (head.empty()) continue;
      ++real;
      inputs.push_back(head);
      inputs.push_back(head.substr(0, 4097));
    }
  }
  if (real == 0) std::printf("fuzz_replay_test: no real recordings (NEUROPOSE_SHARED_DATA)\n");
  for (const std::string& input : inputs) RunAll(input);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("fuzz_replay_test: %zu inputs through 4 fuzzers in %.2f s, every invariant held\n",
              inputs.size(), seconds);
  return 0;
}
