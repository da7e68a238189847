// api_fuzz_replay_test [FILE|DIR...]: runs the API fuzzer's target (fuzz/api_fuzzer.cc, built
// with NEUROPOSE_FUZZ_REPLAY, so without libFuzzer and with any compiler) on the committed
// corpus (NEUROPOSE_API_CORPUS, fuzz/corpus/api: every input that once broke an invariant) and
// on random scripts from a fixed seed; with arguments, on those files instead (a crash file
// from libFuzzer, or a directory of them). A broken invariant aborts (the test fails).
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz/api_checks.h"
#include "fuzz/fuzz_checks.h"
#include "io/text_file.h"
#include "tests/time_scale.h"

int FuzzApi(const uint8_t* data, size_t size);

namespace {

namespace fs = std::filesystem;

// With NEUROPOSE_API_SAVE_INPUT=FILE, each input is written there before it runs: after a
// broken invariant, FILE holds the input to replay (api_fuzz_replay_test FILE).
void Run(const std::string& input) {
  if (const char* save = std::getenv("NEUROPOSE_API_SAVE_INPUT"); save != nullptr) {
    std::FILE* out = std::fopen(save, "wb");
    if (out != nullptr) {
      std::fwrite(input.data(), 1, input.size(), out);
      std::fclose(out);
    }
  }
  FuzzApi(reinterpret_cast<const uint8_t*>(input.data()), input.size());
}

std::string ReadFile(const fs::path& path) {
  absl::StatusOr<std::string> bytes = neuropose::io::ReadTextFile(path.string());
  if (!bytes.ok()) {
    std::fprintf(stderr, "api_fuzz_replay_test: %s\n",
                 std::string(bytes.status().message()).c_str());
    std::exit(1);
  }
  return *std::move(bytes);
}

// Every regular file at `path` (itself, or the files in it, sorted).
std::vector<fs::path> FilesAt(const fs::path& path) {
  std::vector<fs::path> files;
  if (fs::is_directory(path)) {
    for (const fs::directory_entry& entry : fs::directory_iterator(path)) {
      if (entry.is_regular_file()) files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
  } else {
    files.push_back(path);
  }
  return files;
}

}  // namespace

int main(int argc, char** argv) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<fs::path> files;
  for (int i = 1; i < argc; ++i) {
    for (fs::path& file : FilesAt(argv[i])) files.push_back(std::move(file));
  }
  if (argc > 1) {
    for (const fs::path& file : files) {
      Run(ReadFile(file));
      std::printf("%s: ok\n", file.c_str());
    }
    return 0;
  }
  if (const char* corpus = std::getenv("NEUROPOSE_API_CORPUS");
      corpus != nullptr && fs::is_directory(corpus)) {
    files = FilesAt(corpus);
  }
  for (const fs::path& file : files) Run(ReadFile(file));
  // Random scripts: the reading is structure-aware, so random bytes make varied calls. Fewer
  // under the sanitizers (NEUROPOSE_TEST_TIME_SCALE).
  const int random_inputs = std::max(50, 2000 / neuropose::test_support::TimeScale());
  uint64_t state = 0x9E3779B97F4A7C15ull;
  for (int i = 0; i < random_inputs; ++i) {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    std::string bytes(16 + state % 2000, '\0');
    for (char& c : bytes) {
      state ^= state << 13;
      state ^= state >> 7;
      state ^= state << 17;
      c = static_cast<char>(state >> 56);
    }
    Run(bytes);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const neuropose::fuzz::ApiCoverage& c = neuropose::fuzz::Coverage();
  std::printf(
      "api_fuzz_replay_test: %zu corpus inputs and %d random scripts in %.1f s, every "
      "invariant held: %lld calls, %lld frames, %lld answers (%lld poses, %lld about "
      "stacks), %lld refusals, %lld cancelled\n",
      files.size(), random_inputs, seconds, static_cast<long long>(c.calls),
      static_cast<long long>(c.frames), static_cast<long long>(c.answers),
      static_cast<long long>(c.poses), static_cast<long long>(c.stacks),
      static_cast<long long>(c.refused), static_cast<long long>(c.cancelled));
  return 0;
}
