#include "events/csv_events.h"

#include <charconv>
#include <string>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"

namespace neuropose::events {
namespace {

constexpr size_t kMaxLine = 4096;

bool IsSeparator(char c) { return c == ',' || c == ' ' || c == '\t' || c == ';'; }

class CsvDecoder final : public EventDecoder {
 public:
  explicit CsvDecoder(const DecoderOptions& options) { sensor_ = options.sensor; }
  EventFormat format() const override { return EventFormat::kCsv; }

  absl::Status Feed(std::span<const uint8_t> bytes, EventSink& sink) override {
    if (!status_.ok()) return status_;
    size_t start = 0;
    for (size_t i = 0; i < bytes.size(); ++i) {
      if (bytes[i] != '\n') continue;
      const absl::string_view piece(reinterpret_cast<const char*>(bytes.data()) + start, i - start);
      const int64_t line_offset = stats_.bytes - static_cast<int64_t>(line_.size());
      if (line_.empty()) {
        status_ = Line(piece, line_offset);
      } else {
        line_.append(piece.data(), piece.size());
        status_ = Line(line_, line_offset);
        line_.clear();
      }
      stats_.bytes += static_cast<int64_t>(i + 1 - start);
      start = i + 1;
      if (!status_.ok()) {
        FlushEvents(sink);
        return status_;
      }
      if (batch_size_ >= kBatchEvents) FlushEvents(sink);
    }
    const absl::string_view rest(reinterpret_cast<const char*>(bytes.data()) + start,
                                 bytes.size() - start);
    line_.append(rest.data(), rest.size());
    stats_.bytes += static_cast<int64_t>(rest.size());
    FlushEvents(sink);
    if (line_.size() > kMaxLine) {
      ++stats_.lines;
      status_ = TooLong(stats_.bytes - static_cast<int64_t>(line_.size()));
    }
    return status_;
  }

  absl::Status Finish(EventSink& sink) override {
    if (!status_.ok()) return status_;
    if (!line_.empty()) {
      // A last line without a newline is a line.
      status_ = Line(line_, stats_.bytes - static_cast<int64_t>(line_.size()));
      line_.clear();
    }
    FlushEvents(sink);
    if (!status_.ok()) return status_;
    status_ = absl::FailedPreconditionError("decoder already finished");
    return absl::OkStatus();
  }

 private:
  absl::Status Line(absl::string_view line, int64_t offset) {
    ++stats_.lines;
    if (line.size() > kMaxLine) return TooLong(offset);
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line.front() == '#') return absl::OkStatus();
    const bool first = !seen_content_;
    seen_content_ = true;
    if (first) {
      for (const char c : line) {
        if (absl::ascii_isalpha(static_cast<unsigned char>(c))) return absl::OkStatus();
      }
    }
    int64_t fields[4];
    const char* p = line.data();
    const char* const end = line.data() + line.size();
    for (int f = 0; f < 4; ++f) {
      while (p < end && (*p == ' ' || *p == '\t')) ++p;
      if (f > 0) {
        if (p < end && (*p == ',' || *p == ';')) ++p;
        while (p < end && (*p == ' ' || *p == '\t')) ++p;
      }
      const auto [next, error] = std::from_chars(p, end, fields[f]);
      if (error != std::errc() || (next < end && !IsSeparator(*next))) {
        return Bad(offset, "expected four integers t,x,y,p");
      }
      p = next;
    }
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
    if (p != end) return Bad(offset, "more than four fields");
    const int64_t t = fields[0], x = fields[1], y = fields[2], pol = fields[3];
    if (x < 0 || y < 0 || x > 65535 || y > 65535) return Bad(offset, "x or y out of range");
    if (pol != 0 && pol != 1 && pol != -1) return Bad(offset, "polarity must be 0, 1 or -1");
    if (sensor_.known() && (x >= sensor_.width || y >= sensor_.height)) {
      Skip(SkipReason::kOutsideSensor);
      return absl::OkStatus();
    }
    const uint8_t polarity = pol == 1 ? 1 : 0;
    batch_[batch_size_++] =
        CdEvent{t, static_cast<uint16_t>(x), static_cast<uint16_t>(y), polarity};
    stats_.on_events += polarity;
    return absl::OkStatus();
  }

  absl::Status TooLong(int64_t offset) const { return Bad(offset, "line longer than 4096 bytes"); }

  absl::Status Bad(int64_t offset, absl::string_view what) const {
    return absl::InvalidArgumentError(
        absl::StrCat("CSV line ", stats_.lines, " (byte offset ", offset, "): ", what));
  }

  std::string line_;  // the current line's bytes so far (bounded by kMaxLine)
  bool seen_content_ = false;
};

class CsvEncoder final : public EventEncoder {
 public:
  explicit CsvEncoder(const EncoderOptions& options) : sensor_(options.sensor) {}
  EventFormat format() const override { return EventFormat::kCsv; }

  absl::Status AddEvents(std::span<const CdEvent> events, std::string& out) override {
    Header(out);
    for (const CdEvent& e : events) {
      if (e.polarity > 1 || (sensor_.known() && (e.x >= sensor_.width || e.y >= sensor_.height))) {
        return absl::InvalidArgumentError("event does not fit the sensor or has polarity > 1");
      }
      absl::StrAppend(&out, e.t_us, ",", e.x, ",", e.y, e.polarity == 1 ? ",1\n" : ",0\n");
    }
    return absl::OkStatus();
  }

  absl::Status AddTriggers(std::span<const TriggerEvent> triggers, std::string& out) override {
    Header(out);
    dropped_triggers_ += static_cast<int64_t>(triggers.size());
    return absl::OkStatus();
  }

  absl::Status Finish(std::string& out) override {
    Header(out);
    return absl::OkStatus();
  }

 private:
  void Header(std::string& out) {
    if (header_written_) return;
    out += "t,x,y,p\n";
    header_written_ = true;
  }

  const SensorSize sensor_;
  bool header_written_ = false;
};

}  // namespace

std::unique_ptr<EventDecoder> MakeCsvDecoder(const DecoderOptions& options) {
  return std::make_unique<CsvDecoder>(options);
}

std::unique_ptr<EventEncoder> MakeCsvEncoder(const EncoderOptions& options) {
  return std::make_unique<CsvEncoder>(options);
}

}  // namespace neuropose::events
