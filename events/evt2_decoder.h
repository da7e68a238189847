// Prophesee RAW EVT 2.0: 32-bit little-endian words, type in bits [31:28].
//   CD_OFF 0x0 / CD_ON 0x1: time LSB [27:22] (6 bits), x [21:11], y [10:0]
//   EVT_TIME_HIGH 0x8: time MSB [27:0]; time = MSB << 6 | LSB (34 bits, µs); the decoder
//     counts a wrap (2^34 µs) whenever TIME_HIGH goes back
//   EXT_TRIGGER 0xA: time LSB [27:22], channel id [12:8], value [0]
//   OTHERS 0xE, CONTINUED 0xF: vendor extensions (counted, not decoded); others reserved.
#pragma once

#include <memory>

#include "events/event_decoder.h"

namespace neuropose::events {

std::unique_ptr<EventDecoder> MakeEvt2Decoder(const DecoderOptions& options = {});

}  // namespace neuropose::events
