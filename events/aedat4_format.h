// What the AEDAT 4 reader and writer share (aedat4_events.h describes the format): the limits,
// the infoNode XML (read just enough, and written), per-packet LZ4 / zstd frames, and the byte
// layout of a file's parts, which tests and the fuzzer's seeds also use to build files by hand.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "events/event.h"
#include "events/event_encoder.h"

namespace neuropose::events::aedat4 {

inline constexpr absl::string_view kVersionLine = "#!AER-DAT4.0\r\n";
// Largest IOHeader (its size prefix's value) the reader takes.
inline constexpr size_t kMaxHeaderBytes = size_t{16} << 20;
// Largest packet the reader takes: its declared size in the file, and its flatbuffer once
// decompressed. Larger is INVALID_ARGUMENT (declared) or DATA_LOSS (decompressed), decided
// before anything of that size is allocated.
inline constexpr size_t kMaxPacketBytes = size_t{64} << 20;

// The flatbuffers' identifiers (4 characters each).
inline constexpr char kEventsId[] = "EVTS";
inline constexpr char kTriggersId[] = "TRIG";
inline constexpr char kImusId[] = "IMUS";
inline constexpr char kFrameId[] = "FRME";
inline constexpr char kDataTableId[] = "FTAB";

// "NONE", "LZ4", "LZ4_HIGH", "ZSTD", "ZSTD_HIGH": the IOHeader's enum names.
absl::string_view CompressionName(Aedat4Compression compression);

// One output stream of the infoNode: <node name="ID"> under <node name="outInfo">, its
// typeIdentifier, and its info node's sizeX / sizeY (text as written, "" when absent).
struct InfoStream {
  int32_t id = 0;
  std::string type;
  std::string size_x;
  std::string size_y;
};

// The streams of dv's config-tree XML, in document order. INVALID_ARGUMENT for XML that is not
// well formed (as far as this reader looks: tags, quotes, nesting), no outInfo node under the
// root, a stream node whose name is not a non-negative 32-bit id, or a stream id twice.
absl::StatusOr<std::vector<InfoStream>> ParseInfoNode(absl::string_view xml);

// A stream for InfoNodeXml: `size` is written (sizeX, sizeY) when known.
struct InfoStreamSpec {
  int32_t id = 0;
  std::string type;
  std::string output_name;  // originalOutputName, e.g. "events"
  std::string description;  // typeDescription
  SensorSize size;
};

// dv's layout: <dv version="2.0"><node name="outInfo" path=...><node name="ID" ...> with the
// compression, originalModuleName, originalOutputName, typeDescription and typeIdentifier
// attributes, and an info node (sizeX, sizeY, source) where a size is given.
std::string InfoNodeXml(std::span<const InfoStreamSpec> streams, Aedat4Compression compression);

// The version line, then the size-prefixed IOHeader ("IOHE"; every field written, defaults
// too, as dv does).
std::string FileStart(Aedat4Compression compression, absl::string_view info_node,
                      int64_t data_table_position = -1);

// Compresses packets, reusing its contexts.
class Compressor {
 public:
  Compressor();
  ~Compressor();
  Compressor(const Compressor&) = delete;
  Compressor& operator=(const Compressor&) = delete;

  // Appends one packet to `out`: the PacketHeader (stream id, payload size; little-endian
  // int32s), then `flatbuffer` as the payload, compressed as one LZ4 frame (level 0; LZ4_HIGH
  // 9) or one zstd frame (level 3; ZSTD_HIGH 19), or as it is. INVALID_ARGUMENT when the
  // payload would exceed kMaxPacketBytes.
  absl::Status AppendPacket(int32_t stream_id, std::span<const uint8_t> flatbuffer,
                            Aedat4Compression compression, std::string& out);

 private:
  struct Contexts;
  std::unique_ptr<Contexts> contexts_;
};

// Bytes at an address aligned for any scalar (flatbuffers' accessors need their buffer's
// alignment), grown geometrically as bytes are added, so its size follows what arrived, never
// a size that the input only declares.
class ByteBuffer {
 public:
  uint8_t* data() { return data_.get(); }
  const uint8_t* data() const { return data_.get(); }
  size_t size() const { return size_; }
  size_t capacity() const { return capacity_; }
  std::span<const uint8_t> view() const { return {data_.get(), size_}; }
  void clear() { size_ = 0; }
  void Append(std::span<const uint8_t> bytes);
  // Room for at least `n` bytes in all, keeping the contents.
  void Reserve(size_t n);
  // Sets the size to `n` <= capacity(); bytes past the old size are whatever was there.
  void SetSize(size_t n) { size_ = n; }

 private:
  std::unique_ptr<uint8_t[]> data_;
  size_t size_ = 0;
  size_t capacity_ = 0;
};

// Decompresses packets, reusing its contexts.
class Decompressor {
 public:
  Decompressor();
  ~Decompressor();
  Decompressor(const Decompressor&) = delete;
  Decompressor& operator=(const Decompressor&) = delete;

  // Replaces `out` with `payload` decompressed (one or more whole LZ4 or zstd frames; nothing
  // else may follow them). DATA_LOSS, saying why, when the payload is not that or decompresses
  // to more than `limit` bytes (output grows as it is produced: the limit is checked before
  // anything larger is allocated). kNone is not a compression here.
  absl::Status Decompress(Aedat4Compression compression, std::span<const uint8_t> payload,
                          size_t limit, ByteBuffer& out);

 private:
  struct Contexts;
  std::unique_ptr<Contexts> contexts_;
};

}  // namespace neuropose::events::aedat4
