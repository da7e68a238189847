#include "events/raw_format.h"

#include <algorithm>
#include <charconv>
#include <cstring>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace neuropose::events {
namespace {

// A header line longer than this is not a header (bounded memory on garbage input).
constexpr size_t kMaxHeaderLine = 4096;
constexpr size_t kMaxHeaderBytes = 1 << 20;

int ParseInt(absl::string_view text) {
  text = absl::StripAsciiWhitespace(text);
  int value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc() || end != text.data() + text.size() || value < 0) return 0;
  return value;
}

// Sensors by the camera plugin's name, for headers (like the older ones) without a geometry.
SensorSize SensorFromPlugin(absl::string_view plugin) {
  const std::string name = absl::AsciiStrToLower(plugin);
  if (absl::StrContains(name, "genx320")) return {320, 320};
  if (absl::StrContains(name, "imx636") || absl::StrContains(name, "gen41") ||
      absl::StrContains(name, "gen4")) {
    return {1280, 720};
  }
  if (absl::StrContains(name, "gen31") || absl::StrContains(name, "gen3")) return {640, 480};
  return {};
}

}  // namespace

void RawHeader::AddLine(absl::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.empty() || line.front() != '%') return;
  line.remove_prefix(1);
  line = absl::StripLeadingAsciiWhitespace(line);
  const size_t space = line.find(' ');
  std::string key(line.substr(0, space));
  std::string value(space == absl::string_view::npos
                        ? absl::string_view()
                        : absl::StripAsciiWhitespace(line.substr(space + 1)));
  if (key == "evt" && evt.empty()) evt = value;
  if (key == "format") {
    // "EVT3;height=720;width=1280"
    const std::vector<absl::string_view> parts = absl::StrSplit(value, ';');
    const std::string name = absl::AsciiStrToUpper(parts.front());
    if (evt.empty()) {
      if (name == "EVT2") evt = "2.0";
      if (name == "EVT21") evt = "2.1";
      if (name == "EVT3") evt = "3.0";
    }
    SensorSize size;
    for (size_t i = 1; i < parts.size(); ++i) {
      const std::pair<absl::string_view, absl::string_view> kv = absl::StrSplit(parts[i], '=');
      if (kv.first == "width") size.width = ParseInt(kv.second);
      if (kv.first == "height") size.height = ParseInt(kv.second);
    }
    if (size.known()) sensor = size;
  }
  if (key == "geometry") {
    const std::pair<absl::string_view, absl::string_view> wh = absl::StrSplit(value, 'x');
    const SensorSize size{ParseInt(wh.first), ParseInt(wh.second)};
    if (size.known()) sensor = size;
  }
  fields.emplace_back(std::move(key), std::move(value));
}

absl::string_view RawHeader::Get(absl::string_view key) const {
  for (const auto& [k, v] : fields) {
    if (k == key) return v;
  }
  return {};
}

absl::StatusOr<EventFormat> RawFormatFromPrefix(absl::string_view prefix) {
  if (prefix.empty() || prefix.front() != '%') {
    return absl::InvalidArgumentError("not a Prophesee RAW file: no '% ' header line at byte 0");
  }
  RawHeader header;
  size_t start = 0;
  while (start < prefix.size() && prefix[start] == '%') {
    const size_t end = prefix.find('\n', start);
    if (end == absl::string_view::npos) break;
    const absl::string_view line = prefix.substr(start, end - start);
    header.AddLine(line);
    start = end + 1;
    if (line == "% end") break;
  }
  if (header.evt == "2.0") return EventFormat::kEvt2;
  if (header.evt == "3.0") return EventFormat::kEvt3;
  if (header.evt.empty()) {
    return absl::InvalidArgumentError("RAW header has no '% evt' or '% format' line");
  }
  return absl::UnimplementedError(absl::StrCat("RAW EVT ", header.evt, " is not supported"));
}

std::string RawHeaderText(absl::string_view evt, absl::string_view format, SensorSize sensor) {
  std::string text = absl::StrCat("% evt ", evt, "\n% format ", format);
  if (sensor.known()) {
    absl::StrAppend(&text, ";height=", sensor.height, ";width=", sensor.width, "\n% geometry ",
                    sensor.width, "x", sensor.height);
  }
  absl::StrAppend(&text, "\n% integrator_name neuropose\n% end\n");
  return text;
}

RawDecoder::RawDecoder(size_t word_bytes, absl::string_view evt, const DecoderOptions& options)
    : word_bytes_(word_bytes), expected_evt_(evt), options_(options) {
  sensor_ = options.sensor;
  if (!options.expect_header) {
    in_body_ = true;
    status_ = EndHeader();
  }
}

absl::Status RawDecoder::EndHeader() {
  in_body_ = true;
  stats_.header_bytes = stats_.bytes;
  if (options_.expect_header) {
    if (header_.evt.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("RAW header (", stats_.bytes, " bytes) has no '% evt' or '% format' line"));
    }
    if (header_.evt != expected_evt_) {
      return absl::InvalidArgumentError(
          absl::StrCat("RAW header says EVT ", header_.evt, ", expected EVT ", expected_evt_));
    }
  }
  if (!sensor_.known()) {
    sensor_ = header_.sensor;
    if (!sensor_.known()) sensor_ = SensorFromPlugin(header_.Get("plugin_name"));
  }
  if (sensor_.known()) {
    limit_x_ = static_cast<uint32_t>(std::min(sensor_.width, 2048));
    limit_y_ = static_cast<uint32_t>(std::min(sensor_.height, 2048));
  }
  return absl::OkStatus();
}

size_t RawDecoder::ConsumeHeader(std::span<const uint8_t> bytes) {
  size_t used = 0;
  while (used < bytes.size()) {
    const char c = static_cast<char>(bytes[used]);
    if (line_start_) {
      if (c != '%') {
        if (stats_.bytes + static_cast<int64_t>(used) == 0) {
          status_ = absl::InvalidArgumentError(
              "not a Prophesee RAW stream: no '% ' header line at byte 0");
        } else {
          stats_.bytes += static_cast<int64_t>(used);
          status_ = EndHeader();
          stats_.bytes -= static_cast<int64_t>(used);
        }
        return used;
      }
      line_start_ = false;
    }
    ++used;
    if (c == '\n') {
      header_.AddLine(line_);
      const bool end = line_ == "% end" || line_ == "% end\r";
      line_.clear();
      line_start_ = true;
      if (end) {
        stats_.bytes += static_cast<int64_t>(used);
        status_ = EndHeader();
        stats_.bytes -= static_cast<int64_t>(used);
        return used;
      }
      continue;
    }
    line_.push_back(c);
    if (line_.size() > kMaxHeaderLine ||
        stats_.bytes + static_cast<int64_t>(used) > static_cast<int64_t>(kMaxHeaderBytes)) {
      status_ = absl::InvalidArgumentError(absl::StrCat("RAW header line too long at byte offset ",
                                                        stats_.bytes + static_cast<int64_t>(used)));
      return used;
    }
  }
  return used;
}

absl::Status RawDecoder::Feed(std::span<const uint8_t> bytes, EventSink& sink) {
  if (!status_.ok()) return status_;
  if (!in_body_) {
    const size_t used = ConsumeHeader(bytes);
    stats_.bytes += static_cast<int64_t>(used);
    bytes = bytes.subspan(used);
    if (!status_.ok()) return status_;
    if (!in_body_) return absl::OkStatus();
  }
  stats_.bytes += static_cast<int64_t>(bytes.size());
  if (carry_size_ > 0) {
    const size_t take = std::min(word_bytes_ - carry_size_, bytes.size());
    std::memcpy(carry_ + carry_size_, bytes.data(), take);
    carry_size_ += take;
    bytes = bytes.subspan(take);
    if (carry_size_ < word_bytes_) return absl::OkStatus();
    DecodeWords(carry_, 1, sink);
    carry_size_ = 0;
  }
  const size_t words = bytes.size() / word_bytes_;
  if (words > 0) DecodeWords(bytes.data(), words, sink);
  carry_size_ = bytes.size() - words * word_bytes_;
  if (carry_size_ > 0) std::memcpy(carry_, bytes.data() + words * word_bytes_, carry_size_);
  FlushEvents(sink);
  return absl::OkStatus();
}

absl::Status RawDecoder::Finish(EventSink& sink) {
  if (!status_.ok()) return status_;
  FlushEvents(sink);
  if (!in_body_) {
    if (stats_.bytes == 0) {
      status_ = absl::InvalidArgumentError("empty input: no Prophesee RAW header");
      return status_;
    }
    if (!line_start_) {
      stats_.trailing_bytes = static_cast<int64_t>(line_.size());
      status_ = absl::DataLossError(
          absl::StrCat("truncated RAW header: the stream ends inside a header line at byte offset ",
                       stats_.bytes));
      return status_;
    }
    status_ = EndHeader();
    if (!status_.ok()) return status_;
  }
  if (carry_size_ > 0) {
    stats_.trailing_bytes = static_cast<int64_t>(carry_size_);
    status_ = absl::DataLossError(absl::StrCat("truncated stream: ", carry_size_,
                                               " trailing byte(s) at byte offset ",
                                               stats_.bytes - static_cast<int64_t>(carry_size_),
                                               " do not make a whole ", word_bytes_, "-byte word"));
    return status_;
  }
  status_ = absl::FailedPreconditionError("decoder already finished");
  return absl::OkStatus();
}

}  // namespace neuropose::events
