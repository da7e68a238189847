// iniVation AEDAT 4 (dv, dv-processing), read and written (schema: events/aedat4.fbs):
//   "#!AER-DAT4.0\r\n", then the IOHeader: a uint32 size and a size-prefixed flatbuffer
//   ("IOHE") with the compression, dataTablePosition (-1: none) and the infoNode XML (streams
//   by id: typeIdentifier EVTS, TRIG, IMUS, FRME, ...; sizeX / sizeY for events); then packets:
//   int32 stream id, int32 size, `size` bytes of the stream's size-prefixed flatbuffer ("EVTS",
//   "TRIG", ...) as one LZ4 or zstd frame, or uncompressed; a FileDataTable may end the file
//   at dataTablePosition. Everything is little-endian.
// Reading, in bounded memory: at most one packet is held (declared and decompressed sizes up to
// aedat4::kMaxPacketBytes, 64 MiB; larger is an error before any allocation of that size). The
// event stream is the EVTS stream with the lowest id: its Event{timestamp µs, x, y, polarity}
// become CdEvents (ON = 1), those off the sensor (negative x or y included) are counted in
// kOutsideSensor; the sensor is DecoderOptions.sensor, else its sizeX / sizeY (an event on a
// stream without either is INVALID_ARGUMENT). The trigger stream is the TRIG stream with the
// lowest id: the external input's rising and falling edges become triggers on channel 0 (value
// 1 and 0); its other trigger types are counted in kNotInterpreted, unnamed ones in
// kReservedType. Within a stream time never goes back: an event or trigger earlier than the one
// before it is counted in kTimeBackwards. Packets of every other stream (frames, IMU, unknown
// types, further event or trigger streams) are counted in kOtherStream, one per packet, and not
// decompressed. The FileDataTable is skipped (its bytes count in stats().bytes only). Every
// packet of the two decoded streams is verified (flatbuffers::Verifier) before use.
// Errors, with the byte offset: a wrong version line, a bad IOHeader or infoNode, an unknown
// compression, a packet for a stream the infoNode does not declare, a declared size out of
// range, a dataTablePosition inside the header or a packet: INVALID_ARGUMENT; a payload that
// does not decompress or a flatbuffer that does not verify (or has another identifier):
// DATA_LOSS; the stream ending inside the header or a packet, or before its data table:
// DATA_LOSS at Finish (the partial unit's bytes in trailing_bytes).
// Writing: the version line, the IOHeader (EncoderOptions.aedat4_compression, default LZ4;
// dataTablePosition -1, no data table: the output is a stream), an infoNode with stream 0 EVTS
// (sizeX / sizeY from EncoderOptions.sensor, required for any event) and stream 1 TRIG, then
// packets of at most kAedat4PacketElements events or triggers. A packet is closed when the
// other kind arrives, so that decoding gives the same order of events and triggers. Triggers
// on channel 0 are written as the external input's edges; others are left out (counted in
// dropped_triggers()). Within each stream time must not go back, events must lie on the sensor
// (which must fit int16), polarity and trigger values must be 0 or 1: INVALID_ARGUMENT.
#pragma once

#include <cstddef>
#include <memory>

#include "events/event_decoder.h"
#include "events/event_encoder.h"

namespace neuropose::events {

inline constexpr size_t kAedat4PacketElements = 8192;

std::unique_ptr<EventDecoder> MakeAedat4Decoder(const DecoderOptions& options = {});
std::unique_ptr<EventEncoder> MakeAedat4Encoder(const EncoderOptions& options = {});

}  // namespace neuropose::events
