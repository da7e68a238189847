#include <algorithm>
#include <charconv>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "events/aedat4_events.h"
#include "events/aedat4_format.h"
#include "events/aedat4_generated.h"

namespace neuropose::events {
namespace {

namespace fb = ::neuropose::events::aedat4::fb;
using aedat4::ByteBuffer;
using aedat4::Decompressor;
using aedat4::kMaxHeaderBytes;
using aedat4::kMaxPacketBytes;
using aedat4::kVersionLine;

constexpr size_t kPacketHeaderBytes = 8;
constexpr size_t kSizeBytes = 4;
// The "#!AER-DAT" of every AEDAT version line.
constexpr size_t kAedatPrefix = 9;

int32_t ReadInt32(const uint8_t* p) {
  int32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

// A size in pixels from the infoNode's text: 1 to 32767 (x and y are int16), else 0.
int ParseSize(const std::string& text) {
  int value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc() || end != text.data() + text.size() || value < 1 || value > 32767) {
    return 0;
  }
  return value;
}

flatbuffers::Verifier::Options VerifierOptions() {
  flatbuffers::Verifier::Options options;
  options.max_depth = 16;
  // Every trigger or IMU sample is a table: allow as many as a packet can hold.
  options.max_tables = static_cast<flatbuffers::uoffset_t>(kMaxPacketBytes / 8);
  options.check_alignment = true;
  return options;
}

class Aedat4Decoder final : public EventDecoder {
 public:
  explicit Aedat4Decoder(const DecoderOptions& options) { sensor_ = options.sensor; }
  EventFormat format() const override { return EventFormat::kAedat4; }

  absl::Status Feed(std::span<const uint8_t> bytes, EventSink& sink) override {
    if (!status_.ok()) return status_;
    while (!bytes.empty() && status_.ok()) bytes = bytes.subspan(Step(bytes, sink));
    FlushEvents(sink);
    return status_;
  }

  absl::Status Finish(EventSink& sink) override {
    if (!status_.ok()) return status_;
    FlushEvents(sink);
    switch (state_) {
      case State::kVersion:
      case State::kHeaderSize:
      case State::kHeader:
        if (stats_.bytes == 0) {
          status_ = absl::InvalidArgumentError("empty input: no AEDAT 4 version line");
          return status_;
        }
        stats_.trailing_bytes = stats_.bytes;
        status_ = absl::DataLossError(
            absl::StrCat("truncated AEDAT 4 header: the stream ends at byte offset ", stats_.bytes,
                         state_ == State::kVersion
                             ? " inside the version line"
                             : absl::StrCat(" inside the IOHeader (", pending_.size(), " of ",
                                            state_ == State::kHeader ? need_ : 4, " bytes)")));
        return status_;
      case State::kPacketHeader:
        if (pending_.size() > 0) {
          stats_.trailing_bytes = static_cast<int64_t>(pending_.size());
          status_ =
              absl::DataLossError(absl::StrCat("truncated AEDAT 4 packet header at byte offset ",
                                               unit_offset_, ": ", pending_.size(), " of 8 bytes"));
          return status_;
        }
        if (data_table_position_ >= 0) {
          status_ = absl::DataLossError(absl::StrCat(
              "truncated AEDAT 4 file: it ends at byte offset ", stats_.bytes,
              " before its data table (dataTablePosition ", data_table_position_, ")"));
          return status_;
        }
        break;
      case State::kPacketBody:
        stats_.trailing_bytes = static_cast<int64_t>(kPacketHeaderBytes + pending_.size());
        status_ = absl::DataLossError(absl::StrCat(
            "truncated AEDAT 4 packet at byte offset ", packet_offset_, " (stream ", packet_stream_,
            "): its header declares ", need_, " bytes, ", pending_.size(), " follow"));
        return status_;
      case State::kDataTable:
        if (stats_.bytes == data_table_position_) {
          status_ = absl::DataLossError(
              absl::StrCat("truncated AEDAT 4 file: its data table at byte offset ",
                           data_table_position_, " is missing"));
          return status_;
        }
        break;
    }
    status_ = absl::FailedPreconditionError("decoder already finished");
    return absl::OkStatus();
  }

 private:
  enum class State { kVersion, kHeaderSize, kHeader, kPacketHeader, kPacketBody, kDataTable };
  enum class Kind { kEvents, kTriggers, kOther };
  struct Stream {
    int32_t id;
    Kind kind;
  };

  // Consumes the start of `bytes` (at least one byte, unless it changes state), handling each
  // unit (version line, IOHeader size, IOHeader, packet header, packet) once it is whole.
  size_t Step(std::span<const uint8_t> bytes, EventSink& sink) {
    if (state_ == State::kDataTable) {
      stats_.bytes += static_cast<int64_t>(bytes.size());
      return bytes.size();
    }
    if (pending_.size() == 0) unit_offset_ = stats_.bytes;
    if (state_ == State::kPacketBody && pending_.size() == 0 && bytes.size() >= need_) {
      // The whole packet is here: decode it in place.
      const size_t size = need_;
      stats_.bytes += static_cast<int64_t>(size);
      Packet(bytes.first(size), sink);
      return size;
    }
    const size_t take = std::min(need_ - pending_.size(), bytes.size());
    if (state_ == State::kVersion) {
      // Checked as it arrives: other files fail at once, not at Finish.
      const size_t at = pending_.size();
      for (size_t i = 0; i < take; ++i) {
        if (bytes[i] != static_cast<uint8_t>(kVersionLine[at + i])) {
          stats_.bytes += static_cast<int64_t>(i + 1);
          status_ = absl::InvalidArgumentError(
              at + i < kAedatPrefix
                  ? "not an AEDAT 4 file: no '#!AER-DAT4.0' version line at byte 0"
                  : "an AEDAT file, but not AEDAT 4.0: its version line is not '#!AER-DAT4.0'");
          return i + 1;
        }
      }
    }
    // Grown as bytes arrive (doubling), never past the unit's size.
    if (pending_.size() + take > pending_.capacity()) {
      pending_.Reserve(std::min(need_, std::max(pending_.size() + take, 2 * pending_.capacity())));
    }
    pending_.Append(bytes.first(take));
    stats_.bytes += static_cast<int64_t>(take);
    if (pending_.size() < need_) return take;
    switch (state_) {
      case State::kVersion:
        pending_.clear();
        state_ = State::kHeaderSize;
        need_ = kSizeBytes;
        break;
      case State::kHeaderSize: {
        uint32_t size;
        std::memcpy(&size, pending_.data(), 4);
        if (size > kMaxHeaderBytes) {
          status_ = absl::InvalidArgumentError(
              absl::StrCat("AEDAT 4 IOHeader at byte offset ", unit_offset_, " declares ", size,
                           " bytes, more than the ", kMaxHeaderBytes >> 20, " MiB limit"));
          break;
        }
        // The size stays in front: it is the flatbuffer's size prefix.
        state_ = State::kHeader;
        need_ = kSizeBytes + size;
        if (size == 0) Header();
        break;
      }
      case State::kHeader:
        Header();
        break;
      case State::kPacketHeader:
        PacketHeader();
        pending_.clear();
        if (status_.ok() && need_ == 0) Packet({}, sink);
        break;
      case State::kPacketBody:
        Packet(pending_.view(), sink);
        break;
      case State::kDataTable:
        break;
    }
    return take;
  }

  absl::Status HeaderError(absl::string_view what) const {
    return absl::InvalidArgumentError(
        absl::StrCat("AEDAT 4 IOHeader at byte offset ", kVersionLine.size(), ": ", what));
  }

  // The IOHeader (size prefix included) is in pending_.
  void Header() {
    const std::span<const uint8_t> buffer = pending_.view();
    flatbuffers::Verifier verifier(buffer.data(), buffer.size(), VerifierOptions());
    // dv writes the "IOHE" identifier; it is optional in flatbuffers, so not required here.
    if (!verifier.VerifySizePrefixedBuffer<fb::IOHeader>(nullptr)) {
      status_ = HeaderError("not a valid IOHeader flatbuffer");
      return;
    }
    const fb::IOHeader* header = flatbuffers::GetSizePrefixedRoot<fb::IOHeader>(buffer.data());
    const int compression = static_cast<int>(header->compression());
    if (compression < 0 || compression > 4) {
      status_ = HeaderError(absl::StrCat("unknown compression ", compression));
      return;
    }
    compression_ = static_cast<Aedat4Compression>(compression);
    const int64_t header_end = stats_.bytes;
    data_table_position_ = header->data_table_position() < 0 ? -1 : header->data_table_position();
    if (data_table_position_ >= 0 && data_table_position_ < header_end) {
      status_ = HeaderError(absl::StrCat("dataTablePosition ", data_table_position_,
                                         " lies inside the header (", header_end, " bytes)"));
      return;
    }
    if (header->info_node() == nullptr) {
      status_ = HeaderError("no infoNode (the streams' description)");
      return;
    }
    absl::StatusOr<std::vector<aedat4::InfoStream>> info = aedat4::ParseInfoNode(
        absl::string_view(header->info_node()->c_str(), header->info_node()->size()));
    if (!info.ok()) {
      status_ = HeaderError(info.status().message());
      return;
    }
    const aedat4::InfoStream* events = nullptr;
    const aedat4::InfoStream* triggers = nullptr;
    for (const aedat4::InfoStream& stream : *info) {
      if (stream.type == aedat4::kEventsId && (events == nullptr || stream.id < events->id)) {
        events = &stream;
      }
      if (stream.type == aedat4::kTriggersId && (triggers == nullptr || stream.id < triggers->id)) {
        triggers = &stream;
      }
    }
    for (const aedat4::InfoStream& stream : *info) {
      streams_.push_back({stream.id, &stream == events     ? Kind::kEvents
                                     : &stream == triggers ? Kind::kTriggers
                                                           : Kind::kOther});
    }
    std::sort(streams_.begin(), streams_.end(),
              [](const Stream& a, const Stream& b) { return a.id < b.id; });
    if (events != nullptr) {
      if (!sensor_.known() && (!events->size_x.empty() || !events->size_y.empty())) {
        const SensorSize size{ParseSize(events->size_x), ParseSize(events->size_y)};
        if (!size.known()) {
          status_ = HeaderError(absl::StrCat("event stream ", events->id, "'s size '",
                                             events->size_x, "' x '", events->size_y,
                                             "' is not 1 to 32767 pixels each way"));
          return;
        }
        sensor_ = size;
      }
    }
    pending_.clear();
    stats_.header_bytes = header_end;
    EnterPacketHeader();
  }

  void EnterPacketHeader() {
    state_ = stats_.bytes == data_table_position_ ? State::kDataTable : State::kPacketHeader;
    need_ = kPacketHeaderBytes;
  }

  absl::Status PacketError(absl::StatusCode code, absl::string_view what) const {
    return absl::Status(code, absl::StrCat("AEDAT 4 packet at byte offset ", packet_offset_,
                                           " (stream ", packet_stream_, "): ", what));
  }

  void PacketHeader() {
    packet_offset_ = unit_offset_;
    packet_stream_ = ReadInt32(pending_.data());
    const int32_t size = ReadInt32(pending_.data() + 4);
    if (size < 0 || static_cast<size_t>(size) > kMaxPacketBytes) {
      status_ = PacketError(absl::StatusCode::kInvalidArgument,
                            absl::StrCat("declares ", size, " bytes; packets are 0 to ",
                                         kMaxPacketBytes >> 20, " MiB"));
      return;
    }
    const auto it =
        std::lower_bound(streams_.begin(), streams_.end(), packet_stream_,
                         [](const Stream& stream, int32_t id) { return stream.id < id; });
    if (it == streams_.end() || it->id != packet_stream_) {
      status_ =
          PacketError(absl::StatusCode::kInvalidArgument, "a stream the infoNode does not declare");
      return;
    }
    if (data_table_position_ > unit_offset_ &&
        data_table_position_ < unit_offset_ + static_cast<int64_t>(kPacketHeaderBytes) + size) {
      status_ = PacketError(absl::StatusCode::kInvalidArgument,
                            absl::StrCat("the IOHeader's dataTablePosition ", data_table_position_,
                                         " lies inside it (", size, " bytes)"));
      return;
    }
    packet_kind_ = it->kind;
    state_ = State::kPacketBody;
    need_ = static_cast<size_t>(size);
  }

  // The packet's flatbuffer: `payload` itself when uncompressed and aligned, else a copy or its
  // decompression in decoded_.
  std::span<const uint8_t> Flatbuffer(std::span<const uint8_t> payload) {
    if (compression_ == Aedat4Compression::kNone) {
      if (reinterpret_cast<uintptr_t>(payload.data()) % 8 == 0) return payload;
      decoded_.clear();
      decoded_.Append(payload);
      return decoded_.view();
    }
    if (absl::Status status =
            decompressor_.Decompress(compression_, payload, kMaxPacketBytes, decoded_);
        !status.ok()) {
      status_ = PacketError(absl::StatusCode::kDataLoss, status.message());
      return {};
    }
    return decoded_.view();
  }

  template <typename Root>
  const Root* Verified(std::span<const uint8_t> buffer, const char* identifier) {
    if (buffer.size() >= 8 && !flatbuffers::BufferHasIdentifier(buffer.data(), identifier, true)) {
      status_ = PacketError(
          absl::StatusCode::kDataLoss,
          absl::StrCat("holds '",
                       absl::string_view(reinterpret_cast<const char*>(buffer.data()) + 8, 4),
                       "' data, not the stream's ", identifier));
      return nullptr;
    }
    flatbuffers::Verifier verifier(buffer.data(), buffer.size(), VerifierOptions());
    if (!verifier.VerifySizePrefixedBuffer<Root>(identifier)) {
      status_ = PacketError(absl::StatusCode::kDataLoss,
                            absl::StrCat("not a valid size-prefixed ", identifier, " flatbuffer (",
                                         buffer.size(), " bytes)"));
      return nullptr;
    }
    return flatbuffers::GetSizePrefixedRoot<Root>(buffer.data());
  }

  // `payload` may be pending_'s bytes: clear() keeps them in place until the next unit.
  void Packet(std::span<const uint8_t> payload, EventSink& sink) {
    pending_.clear();
    EnterPacketHeader();
    if (packet_kind_ == Kind::kOther) {
      Skip(SkipReason::kOtherStream);
      return;
    }
    const std::span<const uint8_t> buffer = Flatbuffer(payload);
    if (!status_.ok()) return;
    if (packet_kind_ == Kind::kEvents) {
      const fb::EventPacket* packet = Verified<fb::EventPacket>(buffer, aedat4::kEventsId);
      if (packet != nullptr && packet->elements() != nullptr) Events(*packet->elements(), sink);
      return;
    }
    const fb::TriggerPacket* packet = Verified<fb::TriggerPacket>(buffer, aedat4::kTriggersId);
    if (packet == nullptr || packet->elements() == nullptr) return;
    for (const fb::Trigger* trigger : *packet->elements()) {
      const int type = static_cast<int>(trigger->type());
      if (type != static_cast<int>(fb::TriggerType::EXTERNAL_SIGNAL_RISING_EDGE) &&
          type != static_cast<int>(fb::TriggerType::EXTERNAL_SIGNAL_FALLING_EDGE)) {
        Skip(type >= 0 && type <= static_cast<int>(fb::TriggerType::APS_EXPOSURE_END)
                 ? SkipReason::kNotInterpreted
                 : SkipReason::kReservedType);
        continue;
      }
      const int64_t t = trigger->timestamp();
      if (t < last_trigger_t_) {
        Skip(SkipReason::kTimeBackwards);
        continue;
      }
      last_trigger_t_ = t;
      const uint8_t value =
          type == static_cast<int>(fb::TriggerType::EXTERNAL_SIGNAL_RISING_EDGE) ? 1 : 0;
      EmitTrigger(TriggerEvent{t, 0, value}, sink);
    }
  }

  void Events(const flatbuffers::Vector<const fb::Event*>& elements, EventSink& sink) {
    if (elements.size() == 0) return;
    if (!sensor_.known()) {
      status_ = PacketError(absl::StatusCode::kInvalidArgument,
                            "events on a stream whose info node has no sizeX / sizeY (and no "
                            "sensor size in the decoder's options)");
      return;
    }
    const uint32_t width = static_cast<uint32_t>(sensor_.width);
    const uint32_t height = static_cast<uint32_t>(sensor_.height);
    // A vector of structs: the 16-byte structs in place.
    const fb::Event* e = reinterpret_cast<const fb::Event*>(elements.Data());
    const fb::Event* const end = e + elements.size();
    int64_t last_t = last_event_t_;
    int64_t on = 0;
    int64_t outside = 0;
    int64_t backwards = 0;
    while (e < end) {
      CdEvent* out = batch_.data() + batch_size_;
      const size_t room = kBatchEvents - batch_size_;
      const fb::Event* const stop = e + std::min<size_t>(room, static_cast<size_t>(end - e));
      for (; e < stop; ++e) {
        const int64_t t = e->timestamp();
        // Negative x or y wrap to large unsigned values: outside too.
        const uint32_t x = static_cast<uint32_t>(static_cast<int32_t>(e->x()));
        const uint32_t y = static_cast<uint32_t>(static_cast<int32_t>(e->y()));
        if (x >= width || y >= height) [[unlikely]] {
          ++outside;
          continue;
        }
        if (t < last_t) [[unlikely]] {
          ++backwards;
          continue;
        }
        last_t = t;
        const uint8_t polarity = e->polarity() ? 1 : 0;
        *out++ = CdEvent{t, static_cast<uint16_t>(x), static_cast<uint16_t>(y), polarity};
        on += polarity;
      }
      batch_size_ = static_cast<size_t>(out - batch_.data());
      if (batch_size_ >= kBatchEvents) FlushEvents(sink);
    }
    last_event_t_ = last_t;
    stats_.on_events += on;
    Skip(SkipReason::kOutsideSensor, outside);
    Skip(SkipReason::kTimeBackwards, backwards);
  }

  State state_ = State::kVersion;
  ByteBuffer pending_;  // the current unit's bytes so far (IOHeader: with its size prefix)
  size_t need_ = kVersionLine.size();  // the current unit's size
  int64_t unit_offset_ = 0;            // where it starts
  Aedat4Compression compression_ = Aedat4Compression::kNone;
  int64_t data_table_position_ = -1;
  std::vector<Stream> streams_;  // by id
  int64_t packet_offset_ = 0;    // the current packet's header
  int32_t packet_stream_ = 0;
  Kind packet_kind_ = Kind::kOther;
  Decompressor decompressor_;
  ByteBuffer decoded_;
  int64_t last_event_t_ = std::numeric_limits<int64_t>::min();
  int64_t last_trigger_t_ = std::numeric_limits<int64_t>::min();
};

}  // namespace

std::unique_ptr<EventDecoder> MakeAedat4Decoder(const DecoderOptions& options) {
  return std::make_unique<Aedat4Decoder>(options);
}

}  // namespace neuropose::events
