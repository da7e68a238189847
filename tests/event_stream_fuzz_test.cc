// Structure-aware random testing of a stream's event input (server/event_stream.h), as a
// fuzzer would drive it, from a fixed seed so that CI replays the same cases: sequences of
// packed chunks (times that jump by up to 2^63, go back, or sit at INT64_MIN/INT64_MAX;
// coordinates up to 2^32) and RAW chunks (a real header, split anywhere, then random words).
// Invariants after every chunk: no crash (ASan/UBSan in the sanitize build), at most
// kMaxStacksPerChunk stacks with events, stack indices and times in order across the stream,
// each stack's events counted, the memory ledger within its budgets, and every byte charged
// returned once the stacks are released.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "events/event_encoder.h"
#include "server/event_stream.h"
#include "tests/temp_path.h"
#include "tests/test_spose_model.h"
#include "tests/time_scale.h"

namespace neuropose::server {
namespace {

class EventStreamFuzzTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string root = test_support::ProcessTempPath("event_stream_fuzz_models");
    std::filesystem::remove_all(root);
    test_support::WriteTestModel(root);
    absl::StatusOr<ServedModels> models = LoadServedModels(root);
    ASSERT_TRUE(models.ok()) << models.status();
    models_ = new ServedModels(*std::move(models));
  }
  static void TearDownTestSuite() { delete models_; }
  static ServedModels* models_;
};
ServedModels* EventStreamFuzzTest::models_ = nullptr;

// Times as a hostile client picks them.
int64_t NextTime(std::mt19937_64& rng, int64_t t) {
  switch (rng() % 12) {
    case 0:
      return INT64_MAX;
    case 1:
      return INT64_MIN;
    case 2:
      return t - static_cast<int64_t>(rng() % 1'000'000);  // back
    case 3:
      return t + static_cast<int64_t>(rng() >> 1);  // anywhere ahead, up to 2^63
    case 4:
      return static_cast<int64_t>(rng());  // anywhere
    default:
      return t + static_cast<int64_t>(rng() % 20'000);  // a camera's pace
  }
}

v1::EventChunk PackedChunk(std::mt19937_64& rng, int64_t& t) {
  v1::EventChunk chunk;
  v1::PackedEvents& packed = *chunk.mutable_packed();
  const int n = static_cast<int>(rng() % 80);
  for (int i = 0; i < n; ++i) {
    t = NextTime(rng, t);
    packed.add_t_us(t);
    packed.add_x(rng() % 8 == 0 ? static_cast<uint32_t>(rng())
                                : static_cast<uint32_t>(rng() % 346));
    packed.add_y(rng() % 8 == 0 ? static_cast<uint32_t>(rng())
                                : static_cast<uint32_t>(rng() % 260));
    packed.add_on(rng() % 2 == 0);
  }
  return chunk;
}

// A real EVT 3.0 stream of camera-paced events, then random 16-bit words; one in four is
// random bytes from the start (no header: refused).
std::string RawStream(std::mt19937_64& rng) {
  if (rng() % 4 == 0) {
    std::string garbage(1 + rng() % 2000, '\0');
    for (char& c : garbage) c = static_cast<char>(rng());
    return garbage;
  }
  std::unique_ptr<events::EventEncoder> encoder =
      events::MakeEncoder(events::EventFormat::kEvt3, {.sensor = {346, 260}});
  std::vector<events::CdEvent> cd;
  int64_t t = static_cast<int64_t>(rng() % 1'000'000);
  for (int i = 0; i < 200; ++i) {
    t += static_cast<int64_t>(rng() % 3000);
    cd.push_back({t, static_cast<uint16_t>(rng() % 346), static_cast<uint16_t>(rng() % 260),
                  static_cast<uint8_t>(rng() % 2)});
  }
  std::string bytes;
  EXPECT_TRUE(encoder->AddEvents(cd, bytes).ok());
  EXPECT_TRUE(encoder->Finish(bytes).ok());
  const int words = static_cast<int>(rng() % 400);
  for (int i = 0; i < words; ++i) {
    const auto word = static_cast<uint16_t>(rng());
    bytes.append(reinterpret_cast<const char*>(&word), 2);
  }
  return bytes;
}

TEST_F(EventStreamFuzzTest, HostileChunkSequencesKeepEveryInvariant) {
  constexpr int64_t kStreamBudget = 1 << 20;
  std::mt19937_64 rng(20261218);
  int64_t stacks_seen = 0, quiet_seen = 0, refused = 0;
  int dense_checks = 0;
  events::ZeroedFloats buffer;  // a worker's dense stack buffer, reused
  // Fewer under the sanitizers (their NEUROPOSE_TEST_TIME_SCALE), which run ~20x slower.
  const int trials = std::max(100, 2000 / test_support::TimeScale());
  for (int trial = 0; trial < trials; ++trial) {
    std::shared_ptr<StackMemoryLedger> ledger =
        StackMemoryLedger::ForStacks(kStreamBudget, 1 << 22, 1 << 23);
    v1::EventChunk first;
    first.set_model("testnet");
    first.set_stride(static_cast<uint32_t>(rng() % 8));
    absl::StatusOr<std::unique_ptr<EventStream>> stream = EventStream::Create(
        first, *models_, {ledger, StackMemoryLedger::ForFrames(1 << 30, 1 << 30)}, "fuzz");
    ASSERT_TRUE(stream.ok()) << stream.status();
    const bool raw = rng() % 3 == 0;
    const std::string raw_bytes = raw ? RawStream(rng) : "";
    size_t raw_at = 0;
    int64_t t = static_cast<int64_t>(rng() % 1'000'000);
    int64_t last_index = -1, last_start = INT64_MIN;
    std::vector<std::shared_ptr<const SparseStack>> held;
    for (int c = 0; c < 30; ++c) {
      v1::EventChunk chunk;
      if (raw) {
        if (raw_at >= raw_bytes.size()) break;
        const size_t n = 1 + rng() % 700;  // split anywhere, the header included
        chunk.set_raw(raw_bytes.substr(raw_at, n));
        raw_at += n;
      } else {
        chunk = PackedChunk(rng, t);
      }
      absl::StatusOr<EventStream::Fed> fed = (*stream)->Feed(chunk);
      if (!fed.ok()) {
        EXPECT_TRUE(absl::IsInvalidArgument(fed.status())) << fed.status();
        ++refused;
        continue;
      }
      int with_events = 0;
      for (const EventStream::Completed& done : fed->completed) {
        ASSERT_LE(done.first_index, done.last_index);
        EXPECT_GT(done.first_index, last_index) << "trial " << trial << " chunk " << c;
        EXPECT_LT(done.start_t_us, done.end_t_us);
        EXPECT_GE(done.start_t_us, last_start);
        last_index = done.last_index;
        last_start = done.start_t_us;
        if (done.stack != nullptr) {
          ++with_events;
          ++stacks_seen;
          int64_t sum = 0;
          for (const int64_t n : done.stack->info().frame_events) sum += n;
          EXPECT_EQ(sum, done.stack->info().events);
          EXPECT_GT(done.stack->info().events, 0);
          if (dense_checks < 40 && rng() % 4 == 0) {
            // Made dense on a worker's buffer, the counts add up to the events; cleared, the
            // buffer is all zeros again for the next stack.
            ++dense_checks;
            const events::EventStack dense = done.stack->Dense(buffer);
            double total = 0;
            for (const float v : dense.data) total += v;
            EXPECT_EQ(total, static_cast<double>(done.stack->info().events));
            done.stack->Clear(buffer);
            for (const float v : buffer.span()) total += v;
            EXPECT_EQ(total, static_cast<double>(done.stack->info().events));
          }
          held.push_back(done.stack);
        } else {
          ++quiet_seen;
        }
      }
      EXPECT_LE(with_events, EventStream::kMaxStacksPerChunk);
      EXPECT_LE(ledger->total_bytes(), kStreamBudget);
      // Jobs finish at random: their stacks' bytes go back.
      while (!held.empty() && rng() % 2 == 0) held.erase(held.begin());
    }
    held.clear();
    stream->reset();
    EXPECT_EQ(ledger->total_bytes(), 0) << "trial " << trial;
  }
  // The generator reached every kind of answer.
  EXPECT_GT(stacks_seen, trials / 4);
  EXPECT_GT(quiet_seen, trials / 4);
  EXPECT_GT(refused, 0);
  EXPECT_GT(dense_checks, 10);
}

}  // namespace
}  // namespace neuropose::server
