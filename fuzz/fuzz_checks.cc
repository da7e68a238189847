#include "fuzz/fuzz_checks.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "events/event_encoder.h"

namespace neuropose::fuzz {

using events::CdEvent;
using events::DecodeStats;
using events::EventFormat;
using events::SensorSize;
using events::TriggerEvent;

void Fail(const char* file, int line, const char* condition, const std::string& what) {
  std::fprintf(stderr, "fuzz invariant broken at %s:%d: %s\n  %s\n", file, line, condition,
               what.c_str());
  std::fflush(stderr);
  std::abort();
}

void RecordingSink::OnEvents(std::span<const CdEvent> batch) {
  events.insert(events.end(), batch.begin(), batch.end());
  batch_event_sum += static_cast<int64_t>(batch.size());
}

void RecordingSink::OnTriggers(std::span<const TriggerEvent> batch) {
  for (const TriggerEvent& trigger : batch) {
    triggers.push_back(trigger);
    trigger_at.push_back(events.size());
  }
}

namespace {

// splitmix64: the split positions from the input's first bytes.
class SplitRandom {
 public:
  explicit SplitRandom(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }

 private:
  uint64_t state_;
};

uint64_t SeedOf(std::span<const uint8_t> input) {
  uint64_t seed = input.size();
  for (size_t i = 0; i < std::min<size_t>(8, input.size()); ++i) {
    seed = (seed << 8) ^ input[i] ^ (seed >> 56);
  }
  return seed;
}

std::string Describe(const absl::Status& status) { return status.ToString(); }

std::string Describe(const SensorSize& sensor) {
  return absl::StrCat(sensor.width, "x", sensor.height);
}

bool StatsEqual(const DecodeStats& a, const DecodeStats& b) {
  return a.bytes == b.bytes && a.header_bytes == b.header_bytes && a.events == b.events &&
         a.on_events == b.on_events && a.triggers == b.triggers && a.first_t_us == b.first_t_us &&
         a.last_t_us == b.last_t_us && a.time_wraps == b.time_wraps &&
         a.time_steps_back == b.time_steps_back && a.lines == b.lines &&
         a.word_types == b.word_types && a.skipped == b.skipped &&
         a.trailing_bytes == b.trailing_bytes;
}

std::string Describe(const DecodeStats& s) {
  std::string text = absl::StrCat(
      "bytes ", s.bytes, " header ", s.header_bytes, " events ", s.events, " on ", s.on_events,
      " triggers ", s.triggers, " first_t ", s.first_t_us, " last_t ", s.last_t_us, " wraps ",
      s.time_wraps, " lines ", s.lines, " trailing ", s.trailing_bytes, " words");
  for (const int64_t n : s.word_types) absl::StrAppend(&text, " ", n);
  absl::StrAppend(&text, " skipped");
  for (const int64_t n : s.skipped) absl::StrAppend(&text, " ", n);
  return text;
}

// Feeds `input` in the given pieces (sizes summing to the input's), then finishes, checking
// that after an error every later call returns it.
void Decode(EventFormat format, const events::DecoderOptions& options,
            std::span<const uint8_t> input, const std::vector<size_t>& pieces, Decoded& out) {
  const std::unique_ptr<events::EventDecoder> decoder = events::MakeDecoder(format, options);
  NEUROPOSE_FUZZ_CHECK(decoder != nullptr && decoder->format() == format, "MakeDecoder");
  size_t offset = 0;
  for (const size_t piece : pieces) {
    const absl::Status status = decoder->Feed(input.subspan(offset, piece), out.sink);
    offset += piece;
    if (out.status.ok()) {
      out.status = status;
    } else {
      NEUROPOSE_FUZZ_CHECK(status == out.status,
                           absl::StrCat("Feed after the error ", Describe(out.status), " returned ",
                                        Describe(status)));
    }
  }
  NEUROPOSE_FUZZ_CHECK(offset == input.size(), "the pieces cover the input");
  const absl::Status finish = decoder->Finish(out.sink);
  if (out.status.ok()) {
    out.status = finish;
  } else {
    NEUROPOSE_FUZZ_CHECK(finish == out.status,
                         absl::StrCat("Finish after the error ", Describe(out.status), " returned ",
                                      Describe(finish)));
  }
  if (!out.status.ok()) {
    const absl::Status again = decoder->Feed({}, out.sink);
    NEUROPOSE_FUZZ_CHECK(
        again == out.status,
        absl::StrCat("Feed after the error ", Describe(out.status), " returned ", Describe(again)));
  }
  out.stats = decoder->stats();
  out.sensor = decoder->sensor();
}

void Compare(const Decoded& whole, const Decoded& split, const char* how) {
  NEUROPOSE_FUZZ_CHECK(
      whole.status == split.status,
      absl::StrCat(how, ": status ", Describe(split.status), ", whole ", Describe(whole.status)));
  NEUROPOSE_FUZZ_CHECK(whole.sink.events.size() == split.sink.events.size(),
                       absl::StrCat(how, ": ", split.sink.events.size(), " events, whole ",
                                    whole.sink.events.size()));
  const auto [a, b] =
      std::mismatch(whole.sink.events.begin(), whole.sink.events.end(), split.sink.events.begin());
  NEUROPOSE_FUZZ_CHECK(
      a == whole.sink.events.end(),
      absl::StrCat(how, ": event ", a - whole.sink.events.begin(), " differs: t ", b->t_us, " x ",
                   b->x, " y ", b->y, " p ", b->polarity, ", whole t ", a->t_us, " x ", a->x, " y ",
                   a->y, " p ", a->polarity));
  NEUROPOSE_FUZZ_CHECK(whole.sink.triggers == split.sink.triggers,
                       absl::StrCat(how, ": triggers differ"));
  NEUROPOSE_FUZZ_CHECK(whole.sink.trigger_at == split.sink.trigger_at,
                       absl::StrCat(how, ": triggers interleave differently with the events"));
  NEUROPOSE_FUZZ_CHECK(
      whole.sensor == split.sensor,
      absl::StrCat(how, ": sensor ", Describe(split.sensor), ", whole ", Describe(whole.sensor)));
  // After an error other than at the end of the stream, how much of the rest was counted
  // depends on the split; the decode itself does not.
  if (whole.status.ok() || absl::IsDataLoss(whole.status)) {
    NEUROPOSE_FUZZ_CHECK(
        StatsEqual(whole.stats, split.stats),
        absl::StrCat(how, ": stats ", Describe(split.stats), "; whole ", Describe(whole.stats)));
  }
}

// Every event and trigger on its own, and the stats that count them.
void CheckDecoded(const ReaderRules& rules, const Decoded& d, std::span<const uint8_t> input) {
  const DecodeStats& s = d.stats;
  const RecordingSink& sink = d.sink;
  const std::string stats = Describe(s);
  NEUROPOSE_FUZZ_CHECK(s.events == static_cast<int64_t>(sink.events.size()), stats);
  NEUROPOSE_FUZZ_CHECK(s.events == sink.batch_event_sum, stats);
  NEUROPOSE_FUZZ_CHECK(s.triggers == static_cast<int64_t>(sink.triggers.size()), stats);
  const int64_t on = std::count_if(sink.events.begin(), sink.events.end(),
                                   [](const CdEvent& e) { return e.polarity == 1; });
  NEUROPOSE_FUZZ_CHECK(s.on_events == on, absl::StrCat(on, " ON events received; ", stats));
  NEUROPOSE_FUZZ_CHECK(s.bytes >= 0 && s.header_bytes >= 0 && s.on_events >= 0 && s.triggers >= 0 &&
                           s.time_wraps >= 0 && s.lines >= 0 && s.trailing_bytes >= 0,
                       stats);
  for (const int64_t n : s.word_types) NEUROPOSE_FUZZ_CHECK(n >= 0, stats);
  for (const int64_t n : s.skipped) NEUROPOSE_FUZZ_CHECK(n >= 0, stats);
  NEUROPOSE_FUZZ_CHECK(s.header_bytes <= s.bytes, stats);
  NEUROPOSE_FUZZ_CHECK(s.bytes <= static_cast<int64_t>(input.size()), stats);
  if (d.status.ok()) {
    NEUROPOSE_FUZZ_CHECK(s.bytes == static_cast<int64_t>(input.size()), stats);
    NEUROPOSE_FUZZ_CHECK(s.trailing_bytes == 0, stats);
  }
  if (sink.events.empty()) {
    NEUROPOSE_FUZZ_CHECK(s.first_t_us == 0 && s.last_t_us == 0, stats);
  } else {
    NEUROPOSE_FUZZ_CHECK(s.first_t_us == sink.events.front().t_us, stats);
    NEUROPOSE_FUZZ_CHECK(s.last_t_us == sink.events.back().t_us, stats);
  }

  // Inside the sensor the decoder reports, else the format's range.
  uint32_t limit_x = rules.coordinate_range;
  uint32_t limit_y = rules.coordinate_range;
  if (d.sensor.known()) {
    limit_x = std::min(limit_x, static_cast<uint32_t>(d.sensor.width));
    limit_y = std::min(limit_y, static_cast<uint32_t>(d.sensor.height));
  }
  for (size_t i = 0; i < sink.events.size(); ++i) {
    const CdEvent& e = sink.events[i];
    NEUROPOSE_FUZZ_CHECK(
        e.x < limit_x && e.y < limit_y && e.polarity <= 1,
        absl::StrCat("event ", i, " (x ", e.x, ", y ", e.y, ", p ", e.polarity, ") outside ",
                     limit_x, "x", limit_y, ", sensor ", Describe(d.sensor)));
  }
  for (const TriggerEvent& t : sink.triggers) {
    NEUROPOSE_FUZZ_CHECK(t.id <= rules.max_trigger_id && t.value <= 1,
                         absl::StrCat("trigger id ", t.id, " value ", t.value));
  }

  // Times in stream order (events and triggers merged): never back by more than the format
  // allows.
  if (rules.max_time_back >= 0) {
    const int64_t max_back =
        rules.max_time_back +
        std::min<int64_t>(s.time_steps_back, int64_t{1} << 20) * rules.time_step_back_us;
    int64_t latest = INT64_MIN;
    size_t next_trigger = 0;
    const auto check = [&](int64_t t, const char* what, size_t index) {
      NEUROPOSE_FUZZ_CHECK(t >= 0, absl::StrCat(what, " ", index, " at negative time ", t));
      NEUROPOSE_FUZZ_CHECK(latest == INT64_MIN || t >= latest - max_back,
                           absl::StrCat(what, " ", index, " at ", t, " after one at ", latest));
      latest = std::max(latest, t);
    };
    for (size_t i = 0; i <= sink.events.size(); ++i) {
      while (next_trigger < sink.triggers.size() && sink.trigger_at[next_trigger] == i) {
        check(sink.triggers[next_trigger].t_us, "trigger", next_trigger);
        ++next_trigger;
      }
      if (i < sink.events.size()) check(sink.events[i].t_us, "event", i);
    }
  }

  if (rules.word_bytes > 0) {
    // Every whole word after the header has a type; what does not make a word is trailing.
    int64_t words = 0;
    for (const int64_t n : s.word_types) words += n;
    const int64_t body = s.bytes - s.header_bytes;
    const int64_t word_bytes = static_cast<int64_t>(rules.word_bytes);
    if (d.status.ok()) {
      NEUROPOSE_FUZZ_CHECK(words * word_bytes == body, stats);
    } else if (absl::IsDataLoss(d.status)) {
      // At the end: inside the last word, or inside the header (then there is no body).
      NEUROPOSE_FUZZ_CHECK(
          (words * word_bytes + s.trailing_bytes == body && s.trailing_bytes < word_bytes) ||
              (words == 0 && s.header_bytes == 0),
          stats);
    } else {
      // RAW errors other than truncation come from the header, before any word.
      NEUROPOSE_FUZZ_CHECK(absl::IsInvalidArgument(d.status),
                           absl::StrCat("unexpected error ", Describe(d.status)));
      NEUROPOSE_FUZZ_CHECK(words == 0 && s.events == 0 && s.triggers == 0, stats);
    }
  }
  if (rules.check_stats != nullptr) rules.check_stats(d, input);
}

// Encodes the decoded stream into `target` and decodes it again: the same events (and, in the
// reader's own format, the same triggers). A RAW stream whose time went back (a TIME_HIGH step
// back short of a wrap) has no RAW encoding, which keeps time in order: CSV only.
void CheckRoundTrip(const ReaderRules& rules, const Decoded& d, EventFormat target) {
  if (d.stats.time_steps_back > 0 && target != EventFormat::kCsv) return;
  const bool same_format = target == rules.format;
  const bool with_triggers = same_format && target != EventFormat::kCsv;
  events::EncoderOptions encoder_options;
  encoder_options.sensor = d.sensor;
  const std::unique_ptr<events::EventEncoder> encoder =
      events::MakeEncoder(target, encoder_options);
  std::string encoded;
  const std::vector<CdEvent>& all = d.sink.events;
  size_t done = 0;
  const auto add_events = [&](size_t end) {
    if (end == done) return;
    const absl::Status status =
        encoder->AddEvents(std::span<const CdEvent>(all.data() + done, end - done), encoded);
    NEUROPOSE_FUZZ_CHECK(
        status.ok(), absl::StrCat("encoding the decoded events as ", events::FormatId(target), ": ",
                                  Describe(status)));
    done = end;
  };
  if (with_triggers) {
    for (size_t i = 0; i < d.sink.triggers.size(); ++i) {
      add_events(d.sink.trigger_at[i]);
      const absl::Status status =
          encoder->AddTriggers(std::span<const TriggerEvent>(&d.sink.triggers[i], 1), encoded);
      NEUROPOSE_FUZZ_CHECK(
          status.ok(), absl::StrCat("encoding trigger ", i, " as ", events::FormatId(target), ": ",
                                    Describe(status)));
    }
  }
  add_events(all.size());
  const absl::Status finished = encoder->Finish(encoded);
  NEUROPOSE_FUZZ_CHECK(finished.ok(), Describe(finished));

  events::DecoderOptions decoder_options;
  // CSV has no header to carry the sensor.
  if (target == EventFormat::kCsv) decoder_options.sensor = d.sensor;
  Decoded again;
  Decode(target, decoder_options,
         std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(encoded.data()), encoded.size()),
         {encoded.size()}, again);
  const std::string how =
      absl::StrCat(events::FormatId(rules.format), " -> ", events::FormatId(target), " -> decoded");
  NEUROPOSE_FUZZ_CHECK(again.status.ok(), absl::StrCat(how, ": ", Describe(again.status)));
  NEUROPOSE_FUZZ_CHECK(
      again.sink.events.size() == all.size(),
      absl::StrCat(how, ": ", again.sink.events.size(), " events of ", all.size()));
  const auto [a, b] = std::mismatch(all.begin(), all.end(), again.sink.events.begin());
  NEUROPOSE_FUZZ_CHECK(a == all.end(),
                       absl::StrCat(how, ": event ", a - all.begin(), " t ", a->t_us, " x ", a->x,
                                    " y ", a->y, " p ", a->polarity, " came back as t ", b->t_us,
                                    " x ", b->x, " y ", b->y, " p ", b->polarity));
  if (with_triggers) {
    NEUROPOSE_FUZZ_CHECK(again.sink.triggers == d.sink.triggers, how + ": triggers differ");
    NEUROPOSE_FUZZ_CHECK(again.sink.trigger_at == d.sink.trigger_at,
                         how + ": triggers interleave differently");
  } else {
    NEUROPOSE_FUZZ_CHECK(again.sink.triggers.empty(), how + ": triggers out of nowhere");
  }
  if (target != EventFormat::kCsv) {
    NEUROPOSE_FUZZ_CHECK(
        again.sensor == d.sensor,
        absl::StrCat(how, ": sensor ", Describe(again.sensor), " of ", Describe(d.sensor)));
  }
}

}  // namespace

int CheckReader(const ReaderRules& rules, const uint8_t* data, size_t size) {
  const std::span<const uint8_t> input(data, size);
  const events::DecoderOptions options = rules.options(input);

  Decoded whole;
  Decode(rules.format, options, input, {size}, whole);
  CheckDecoded(rules, whole, input);

  // Pieces of 0 bytes, a few bytes (inside a word or a line) and larger runs.
  SplitRandom random(SeedOf(input));
  std::vector<size_t> pieces;
  for (size_t left = size; left > 0;) {
    const uint64_t r = random.Next();
    size_t piece = 0;
    switch (r & 3) {
      case 0:
        piece = 0;
        break;
      case 1:
        piece = 1 + (r >> 8) % 3;
        break;
      case 2:
        piece = 1 + (r >> 8) % 64;
        break;
      default:
        piece = 1 + (r >> 8) % left;
        break;
    }
    piece = std::min(piece, left);
    pieces.push_back(piece);
    left -= piece;
  }
  Decoded split;
  Decode(rules.format, options, input, pieces, split);
  Compare(whole, split, "split feed");

  if (size <= 1024) {
    Decoded bytewise;
    Decode(rules.format, options, input, std::vector<size_t>(size, 1), bytewise);
    Compare(whole, bytewise, "byte-at-a-time feed");
  }

  // The encoders hold any decoded stream, except one whose TIME_HIGH wrapped over 2^20 times
  // (megabytes of input; the encoder refuses such jumps).
  if (whole.stats.time_wraps <= (int64_t{1} << 20)) {
    for (const EventFormat target : rules.round_trips) CheckRoundTrip(rules, whole, target);
  }
  return 0;
}

}  // namespace neuropose::fuzz
