// make_fuzz_seeds OUT_DIR [SHARED_DATA_DIR]: writes the seed corpora OUT_DIR/evt2_fuzzer,
// OUT_DIR/evt3_fuzzer, OUT_DIR/csv_fuzzer and OUT_DIR/aedat4_fuzzer: our encoders' samples
// (fuzz/seed_inputs.h) and, when SHARED_DATA_DIR/events holds the real recordings, their first
// 16 KiB (and, for the CSV and AEDAT 4 readers, the first events of each converted).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "events/event_encoder.h"
#include "fuzz/fuzz_checks.h"
#include "fuzz/seed_inputs.h"

namespace {

namespace fs = std::filesystem;
using neuropose::events::EventFormat;

constexpr size_t kRealHeadBytes = 16 << 10;

bool Write(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return static_cast<bool>(out);
}

// The first events of a RAW recording's head, as CSV or AEDAT 4 (with the header's sensor).
std::string Converted(const std::string& raw, EventFormat format, EventFormat target) {
  neuropose::fuzz::RecordingSink sink;
  const std::unique_ptr<neuropose::events::EventDecoder> decoder =
      neuropose::events::MakeDecoder(format);
  // The head ends inside a word or a vector run: only the events matter here.
  (void)decoder->Feed(
      std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(raw.data()), raw.size()), sink);
  if (sink.events.size() > 200) sink.events.resize(200);
  const std::unique_ptr<neuropose::events::EventEncoder> encoder =
      neuropose::events::MakeEncoder(target, {.sensor = decoder->sensor()});
  std::string out;
  if (!encoder->AddEvents(sink.events, out).ok() || !encoder->Finish(out).ok()) return "";
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: make_fuzz_seeds OUT_DIR [SHARED_DATA_DIR]\n");
    return 2;
  }
  const fs::path out_dir = argv[1];
  const fs::path data_dir = argc == 3 ? fs::path(argv[2]) / "events" : fs::path();
  struct Reader {
    const char* fuzzer;
    EventFormat format;
    const char* recording;  // in SHARED_DATA_DIR/events, "" for none
  };
  const Reader readers[] = {{"evt2_fuzzer", EventFormat::kEvt2, "evt2_sample.raw"},
                            {"evt3_fuzzer", EventFormat::kEvt3, "evt3_sample.raw"},
                            {"csv_fuzzer", EventFormat::kCsv, ""},
                            {"aedat4_fuzzer", EventFormat::kAedat4, ""}};
  for (const Reader& reader : readers) {
    const fs::path dir = out_dir / reader.fuzzer;
    std::error_code error;
    fs::create_directories(dir, error);
    if (error) {
      std::fprintf(stderr, "make_fuzz_seeds: cannot create %s: %s\n", dir.c_str(),
                   error.message().c_str());
      return 1;
    }
    std::vector<std::pair<std::string, std::string>> seeds;  // name, bytes
    int n = 0;
    for (std::string& sample : neuropose::fuzz::EncodedSamples(reader.format)) {
      seeds.emplace_back("encoder-" + std::to_string(n++), std::move(sample));
    }
    if (!data_dir.empty()) {
      for (const Reader& raw : readers) {
        if (*raw.recording == '\0') continue;
        const std::string head =
            neuropose::fuzz::FileHead((data_dir / raw.recording).string(), kRealHeadBytes);
        if (head.empty()) continue;
        if (raw.format == reader.format) {
          seeds.emplace_back(std::string("real-head-") + raw.recording, head);
        } else if (reader.format == EventFormat::kCsv || reader.format == EventFormat::kAedat4) {
          seeds.emplace_back(
              absl::StrCat("real-", neuropose::events::FormatId(reader.format), "-", raw.recording),
              Converted(head, raw.format, reader.format));
        }
      }
    }
    for (const auto& [name, bytes] : seeds) {
      if (!Write(dir / name, bytes)) {
        std::fprintf(stderr, "make_fuzz_seeds: cannot write %s\n", (dir / name).c_str());
        return 1;
      }
    }
    std::printf("%s: %zu seeds in %s\n", reader.fuzzer, seeds.size(), dir.c_str());
  }
  return 0;
}
