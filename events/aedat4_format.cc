#include "events/aedat4_format.h"

#include <algorithm>
#include <charconv>
#include <cstring>
#include <limits>

#include <lz4frame.h>
#include <zstd.h>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "events/aedat4_generated.h"

namespace neuropose::events::aedat4 {
namespace {

namespace fb = ::neuropose::events::aedat4::fb;

// XML text with the five predefined entities and character references decoded (others are
// kept as written).
std::string DecodeEntities(absl::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '&') {
      out.push_back(text[i]);
      continue;
    }
    const size_t semi = text.find(';', i);
    if (semi == absl::string_view::npos || semi - i > 10) {
      out.push_back('&');
      continue;
    }
    const absl::string_view name = text.substr(i + 1, semi - i - 1);
    char c = 0;
    if (name == "lt") c = '<';
    if (name == "gt") c = '>';
    if (name == "amp") c = '&';
    if (name == "quot") c = '"';
    if (name == "apos") c = '\'';
    if (c == 0 && name.size() > 1 && name[0] == '#') {
      const bool hex = name[1] == 'x' || name[1] == 'X';
      const absl::string_view digits = name.substr(hex ? 2 : 1);
      uint32_t code = 0;
      const auto [end, error] =
          std::from_chars(digits.data(), digits.data() + digits.size(), code, hex ? 16 : 10);
      if (error == std::errc() && end == digits.data() + digits.size() && code > 0 && code < 128) {
        c = static_cast<char>(code);
      }
    }
    if (c == 0) {
      out.push_back('&');
      continue;
    }
    out.push_back(c);
    i = semi;
  }
  return out;
}

absl::Status XmlError(size_t at, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("infoNode XML: ", what, " at character ", at));
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

struct Element {
  std::string tag;
  std::string name;  // the name attribute (nodes)
  std::string key;   // the key attribute (attrs)
  std::string text;
  int stream = -1;  // index into the streams, for a stream node
};

// Parses one start tag's inside ("node name='0' path='/x/'"), without '<', '>' and a final '/'.
absl::Status ParseStartTag(absl::string_view inside, size_t at, Element& element) {
  size_t i = 0;
  while (i < inside.size() && !IsSpace(inside[i])) ++i;
  element.tag = std::string(inside.substr(0, i));
  if (element.tag.empty()) return XmlError(at, "a tag without a name");
  while (true) {
    while (i < inside.size() && IsSpace(inside[i])) ++i;
    if (i == inside.size()) return absl::OkStatus();
    const size_t name_start = i;
    while (i < inside.size() && inside[i] != '=' && !IsSpace(inside[i])) ++i;
    const absl::string_view name = inside.substr(name_start, i - name_start);
    while (i < inside.size() && IsSpace(inside[i])) ++i;
    if (name.empty() || i == inside.size() || inside[i] != '=') {
      return XmlError(
          at, absl::StrCat("attribute '", name, "' of <", element.tag, "> without a quoted value"));
    }
    ++i;
    while (i < inside.size() && IsSpace(inside[i])) ++i;
    if (i == inside.size() || (inside[i] != '"' && inside[i] != '\'')) {
      return XmlError(
          at, absl::StrCat("attribute '", name, "' of <", element.tag, "> without a quoted value"));
    }
    const char quote = inside[i++];
    const size_t end = inside.find(quote, i);
    if (end == absl::string_view::npos) {
      return XmlError(at, absl::StrCat("attribute '", name, "' of <", element.tag,
                                       "> without its closing quote"));
    }
    const std::string value = DecodeEntities(inside.substr(i, end - i));
    if (name == "name") element.name = value;
    if (name == "key") element.key = value;
    i = end + 1;
  }
}

}  // namespace

absl::string_view CompressionName(Aedat4Compression compression) {
  switch (compression) {
    case Aedat4Compression::kNone:
      return "NONE";
    case Aedat4Compression::kLz4:
      return "LZ4";
    case Aedat4Compression::kLz4High:
      return "LZ4_HIGH";
    case Aedat4Compression::kZstd:
      return "ZSTD";
    case Aedat4Compression::kZstdHigh:
      return "ZSTD_HIGH";
  }
  return "UNKNOWN";
}

namespace {

// The <?...?>, <!--...--> or <![CDATA[...]]> at xml[lt], skipped; CDATA's text goes to `open`
// (the element it sits in, if any). Returns the position after it.
absl::StatusOr<size_t> SkipMarkup(absl::string_view xml, size_t lt, Element* open) {
  const absl::string_view rest = xml.substr(lt);
  const absl::string_view end = rest[1] == '?' ? "?>" : rest[2] == '-' ? "-->" : "]]>";
  const size_t stop = rest.find(end);
  if (stop == absl::string_view::npos) return XmlError(lt, "an unterminated <? or <!");
  if (rest[2] == '[' && open != nullptr) {
    const absl::string_view data = rest.substr(9, stop - 9);
    open->text.append(data.data(), data.size());
  }
  return lt + stop + end.size();
}

// A <node> directly under outInfo (at xml offset `at`): its name is a new stream's id.
absl::Status OpenStreamNode(size_t at, Element& node, std::vector<InfoStream>& streams) {
  int32_t id = -1;
  const auto [end, error] =
      std::from_chars(node.name.data(), node.name.data() + node.name.size(), id);
  if (error != std::errc() || end != node.name.data() + node.name.size() || id < 0) {
    return XmlError(at, absl::StrCat("outInfo's node '", node.name, "' is not a stream id"));
  }
  for (const InfoStream& stream : streams) {
    if (stream.id == id) return XmlError(at, absl::StrCat("stream ", id, " twice"));
  }
  node.stream = static_cast<int>(streams.size());
  streams.push_back(InfoStream{.id = id});
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<InfoStream>> ParseInfoNode(absl::string_view xml) {
  std::vector<InfoStream> streams;
  std::vector<Element> stack;
  bool seen_root = false;
  bool seen_out_info = false;
  // The element at depth d (1 = the root) is stack[d - 1].
  const auto in_stream = [&](size_t depth) {
    return stack.size() >= depth && depth >= 3 && stack[1].tag == "node" &&
           stack[1].name == "outInfo" && stack[2].stream >= 0;
  };
  const auto close = [&](Element& element) {
    const std::string text(absl::StripAsciiWhitespace(DecodeEntities(element.text)));
    const size_t depth = stack.size();
    if (element.tag != "attr") return;
    if (depth == 4 && in_stream(3) && element.key == "typeIdentifier") {
      streams[static_cast<size_t>(stack[2].stream)].type = text;
    }
    if (depth == 5 && in_stream(3) && stack[3].tag == "node" && stack[3].name == "info") {
      InfoStream& stream = streams[static_cast<size_t>(stack[2].stream)];
      if (element.key == "sizeX") stream.size_x = text;
      if (element.key == "sizeY") stream.size_y = text;
    }
  };
  size_t i = 0;
  while (i < xml.size()) {
    const size_t lt = xml.find('<', i);
    const absl::string_view text =
        xml.substr(i, lt == absl::string_view::npos ? absl::string_view::npos : lt - i);
    if (!stack.empty()) {
      stack.back().text.append(text.data(), text.size());
    } else if (!absl::StripAsciiWhitespace(text).empty()) {
      return XmlError(i, "text outside the root element");
    }
    if (lt == absl::string_view::npos) break;
    const absl::string_view rest = xml.substr(lt);
    if (absl::StartsWith(rest, "<?") || absl::StartsWith(rest, "<!--") ||
        absl::StartsWith(rest, "<![CDATA[")) {
      ASSIGN_OR_RETURN(i, SkipMarkup(xml, lt, stack.empty() ? nullptr : &stack.back()));
      continue;
    }
    const size_t gt = xml.find('>', lt);
    if (gt == absl::string_view::npos) return XmlError(lt, "an unterminated tag");
    i = gt + 1;
    absl::string_view inside = xml.substr(lt + 1, gt - lt - 1);
    if (absl::StartsWith(inside, "!")) continue;  // <!DOCTYPE ...>
    if (absl::StartsWith(inside, "/")) {
      const absl::string_view tag = absl::StripAsciiWhitespace(inside.substr(1));
      if (stack.empty() || stack.back().tag != tag) {
        return XmlError(lt, absl::StrCat("</", tag, "> closes no open <", tag, ">"));
      }
      close(stack.back());
      stack.pop_back();
      continue;
    }
    const bool empty = absl::EndsWith(inside, "/");
    if (empty) inside.remove_suffix(1);
    Element element;
    RETURN_IF_ERROR(ParseStartTag(inside, lt, element));
    if (stack.empty()) {
      if (seen_root) return XmlError(lt, "a second root element");
      seen_root = true;
    }
    stack.push_back(std::move(element));
    Element& top = stack.back();
    if (stack.size() == 2 && top.tag == "node" && top.name == "outInfo") seen_out_info = true;
    if (stack.size() == 3 && stack[1].tag == "node" && stack[1].name == "outInfo" &&
        top.tag == "node") {
      RETURN_IF_ERROR(OpenStreamNode(lt, top, streams));
    }
    if (empty) {
      close(stack.back());
      stack.pop_back();
    }
  }
  if (!stack.empty())
    return XmlError(xml.size(), absl::StrCat("<", stack.back().tag, "> unclosed"));
  if (!seen_root) return XmlError(0, "no root element");
  if (!seen_out_info) {
    return absl::InvalidArgumentError(
        "infoNode XML has no <node name=\"outInfo\"> under its root: no streams");
  }
  return streams;
}

std::string InfoNodeXml(std::span<const InfoStreamSpec> streams, Aedat4Compression compression) {
  const absl::string_view kRoot = "/mainloop/Recorder/outInfo/";
  std::string xml =
      absl::StrCat("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<dv version=\"2.0\">\n",
                   "    <node name=\"outInfo\" path=\"", kRoot, "\">\n");
  for (const InfoStreamSpec& s : streams) {
    absl::StrAppend(&xml, "        <node name=\"", s.id, "\" path=\"", kRoot, s.id, "/\">\n");
    const auto attr = [&xml](absl::string_view key, absl::string_view type, absl::string_view value,
                             absl::string_view indent) {
      absl::StrAppend(&xml, indent, "<attr key=\"", key, "\" type=\"", type, "\">", value,
                      "</attr>\n");
    };
    const absl::string_view in = "            ";
    attr("compression", "string", CompressionName(compression), in);
    attr("originalModuleName", "string", "neuropose", in);
    attr("originalOutputName", "string", s.output_name, in);
    attr("typeDescription", "string", s.description, in);
    attr("typeIdentifier", "string", s.type, in);
    if (s.size.known()) {
      absl::StrAppend(&xml, in, "<node name=\"info\" path=\"", kRoot, s.id, "/info/\">\n");
      attr("sizeX", "int", absl::StrCat(s.size.width), "                ");
      attr("sizeY", "int", absl::StrCat(s.size.height), "                ");
      attr("source", "string", "neuropose", "                ");
      absl::StrAppend(&xml, in, "</node>\n");
    }
    absl::StrAppend(&xml, "        </node>\n");
  }
  absl::StrAppend(&xml, "    </node>\n</dv>\n");
  return xml;
}

std::string FileStart(Aedat4Compression compression, absl::string_view info_node,
                      int64_t data_table_position) {
  flatbuffers::FlatBufferBuilder builder(1024 + info_node.size());
  builder.ForceDefaults(true);
  const auto info = builder.CreateString(info_node.data(), info_node.size());
  const auto header =
      fb::CreateIOHeader(builder, static_cast<fb::CompressionType>(static_cast<int>(compression)),
                         data_table_position, info);
  builder.FinishSizePrefixed(header, fb::IOHeaderIdentifier());
  std::string out(kVersionLine);
  out.append(reinterpret_cast<const char*>(builder.GetBufferPointer()), builder.GetSize());
  return out;
}

struct Compressor::Contexts {
  ZSTD_CCtx* zstd = nullptr;
  ~Contexts() { ZSTD_freeCCtx(zstd); }
};

Compressor::Compressor() : contexts_(std::make_unique<Contexts>()) {}
Compressor::~Compressor() = default;

absl::Status Compressor::AppendPacket(int32_t stream_id, std::span<const uint8_t> flatbuffer,
                                      Aedat4Compression compression, std::string& out) {
  const size_t start = out.size();
  out.resize(start + 8);
  size_t payload = 0;
  switch (compression) {
    case Aedat4Compression::kNone:
      out.append(reinterpret_cast<const char*>(flatbuffer.data()), flatbuffer.size());
      payload = flatbuffer.size();
      break;
    case Aedat4Compression::kLz4:
    case Aedat4Compression::kLz4High: {
      LZ4F_preferences_t preferences;
      std::memset(&preferences, 0, sizeof preferences);
      preferences.frameInfo.blockSizeID = LZ4F_max64KB;
      preferences.frameInfo.blockMode = LZ4F_blockLinked;
      preferences.frameInfo.contentSize = flatbuffer.size();
      preferences.compressionLevel = compression == Aedat4Compression::kLz4 ? 0 : 9;
      const size_t bound = LZ4F_compressFrameBound(flatbuffer.size(), &preferences);
      out.resize(start + 8 + bound);
      payload = LZ4F_compressFrame(out.data() + start + 8, bound, flatbuffer.data(),
                                   flatbuffer.size(), &preferences);
      if (LZ4F_isError(payload)) {
        out.resize(start);
        return absl::InternalError(
            absl::StrCat("LZ4 frame compression failed: ", LZ4F_getErrorName(payload)));
      }
      break;
    }
    case Aedat4Compression::kZstd:
    case Aedat4Compression::kZstdHigh: {
      if (contexts_->zstd == nullptr) contexts_->zstd = ZSTD_createCCtx();
      const size_t bound = ZSTD_compressBound(flatbuffer.size());
      out.resize(start + 8 + bound);
      payload =
          ZSTD_compressCCtx(contexts_->zstd, out.data() + start + 8, bound, flatbuffer.data(),
                            flatbuffer.size(), compression == Aedat4Compression::kZstd ? 3 : 19);
      if (ZSTD_isError(payload)) {
        out.resize(start);
        return absl::InternalError(
            absl::StrCat("zstd compression failed: ", ZSTD_getErrorName(payload)));
      }
      break;
    }
  }
  if (payload > kMaxPacketBytes) {
    out.resize(start);
    return absl::InvalidArgumentError(absl::StrCat(
        "AEDAT 4 packet of ", payload, " bytes exceeds the ", kMaxPacketBytes >> 20, " MiB limit"));
  }
  out.resize(start + 8 + payload);
  const int32_t size = static_cast<int32_t>(payload);
  std::memcpy(out.data() + start, &stream_id, 4);
  std::memcpy(out.data() + start + 4, &size, 4);
  return absl::OkStatus();
}

void ByteBuffer::Reserve(size_t n) {
  if (n <= capacity_) return;
  std::unique_ptr<uint8_t[]> data(new uint8_t[n]);
  if (size_ > 0) std::memcpy(data.get(), data_.get(), size_);
  data_ = std::move(data);
  capacity_ = n;
}

void ByteBuffer::Append(std::span<const uint8_t> bytes) {
  if (bytes.empty()) return;
  if (size_ + bytes.size() > capacity_) Reserve(std::max(size_ + bytes.size(), 2 * capacity_));
  std::memcpy(data_.get() + size_, bytes.data(), bytes.size());
  size_ += bytes.size();
}

struct Decompressor::Contexts {
  LZ4F_dctx* lz4 = nullptr;
  ZSTD_DCtx* zstd = nullptr;
  ~Contexts() {
    if (lz4 != nullptr) LZ4F_freeDecompressionContext(lz4);
    ZSTD_freeDCtx(zstd);
  }
};

Decompressor::Decompressor() : contexts_(std::make_unique<Contexts>()) {}
Decompressor::~Decompressor() = default;

absl::Status Decompressor::Decompress(Aedat4Compression compression,
                                      std::span<const uint8_t> payload, size_t limit,
                                      ByteBuffer& out) {
  out.clear();
  const bool lz4 =
      compression == Aedat4Compression::kLz4 || compression == Aedat4Compression::kLz4High;
  const absl::string_view kind = lz4 ? "LZ4 frame" : "zstd frame";
  if (payload.empty()) return absl::DataLossError(absl::StrCat("an empty ", kind));
  // A first guess; the output grows (doubling, up to the limit) as it is produced.
  out.Reserve(std::min(limit, std::max<size_t>(size_t{64} << 10, 4 * payload.size())));
  const auto grow = [&]() -> bool {
    if (out.capacity() >= limit) return false;
    out.Reserve(std::min(limit, 2 * out.capacity()));
    return true;
  };
  const auto too_large = [&] {
    return absl::DataLossError(
        absl::StrCat("the ", kind, " decompresses to more than ", limit, " bytes"));
  };
  if (lz4) {
    if (contexts_->lz4 == nullptr) {
      const size_t made = LZ4F_createDecompressionContext(&contexts_->lz4, LZ4F_VERSION);
      if (LZ4F_isError(made)) return absl::InternalError("cannot make an LZ4 context");
    }
    LZ4F_resetDecompressionContext(contexts_->lz4);
    const uint8_t* in = payload.data();
    size_t left = payload.size();
    while (true) {
      if (out.size() == out.capacity() && !grow()) return too_large();
      size_t produced = out.capacity() - out.size();
      size_t consumed = left;
      const size_t hint = LZ4F_decompress(contexts_->lz4, out.data() + out.size(), &produced, in,
                                          &consumed, nullptr);
      if (LZ4F_isError(hint)) {
        LZ4F_resetDecompressionContext(contexts_->lz4);
        return absl::DataLossError(
            absl::StrCat("not a valid LZ4 frame (", LZ4F_getErrorName(hint), ")"));
      }
      out.SetSize(out.size() + produced);
      in += consumed;
      left -= consumed;
      // 0: a frame ended; the next bytes, if any, start another one.
      if (hint == 0 && left == 0) return absl::OkStatus();
      if (produced == 0 && consumed == 0 && out.size() < out.capacity()) {
        LZ4F_resetDecompressionContext(contexts_->lz4);
        return absl::DataLossError("a truncated LZ4 frame");
      }
    }
  }
  if (contexts_->zstd == nullptr) contexts_->zstd = ZSTD_createDCtx();
  if (contexts_->zstd == nullptr) return absl::InternalError("cannot make a zstd context");
  ZSTD_DCtx_reset(contexts_->zstd, ZSTD_reset_session_only);
  ZSTD_inBuffer in{payload.data(), payload.size(), 0};
  while (true) {
    if (out.size() == out.capacity() && !grow()) return too_large();
    ZSTD_outBuffer output{out.data(), out.capacity(), out.size()};
    const size_t in_before = in.pos;
    const size_t hint = ZSTD_decompressStream(contexts_->zstd, &output, &in);
    if (ZSTD_isError(hint)) {
      ZSTD_DCtx_reset(contexts_->zstd, ZSTD_reset_session_only);
      return absl::DataLossError(
          absl::StrCat("not a valid zstd frame (", ZSTD_getErrorName(hint), ")"));
    }
    const bool stalled = in.pos == in_before && output.pos == out.size();
    out.SetSize(output.pos);
    // 0: a frame ended (and was flushed); the next bytes, if any, start another one.
    if (hint == 0 && in.pos == in.size) return absl::OkStatus();
    if ((in.pos == in.size || stalled) && output.pos < output.size) {
      ZSTD_DCtx_reset(contexts_->zstd, ZSTD_reset_session_only);
      return absl::DataLossError("a truncated zstd frame");
    }
  }
}

}  // namespace neuropose::events::aedat4
