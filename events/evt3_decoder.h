// Prophesee RAW EVT 3.0: 16-bit little-endian words, type in bits [15:12], decoded against a
// state (row, base x, polarity, time):
//   EVT_ADDR_Y 0x0: y [10:0] (system type [11] ignored)
//   EVT_ADDR_X 0x2: one event at x [10:0], polarity [11], on the current row and time
//   VECT_BASE_X 0x3: base x [10:0] and polarity [11] for the vectors that follow
//   VECT_12 0x4 / VECT_8 0x5: events at base x + i for each set bit i of [11:0] / [7:0];
//     the base x then advances by 12 / 8
//   EVT_TIME_LOW 0x6: time [11:0];  EVT_TIME_HIGH 0x8: time [23:12]
//   EXT_TRIGGER 0xA: value [0], channel id [11:8]
//   CONTINUED_4 0x7, OTHERS 0xE, CONTINUED_12 0xF: counted, not decoded; others reserved.
// The 24-bit time wraps every 2^24 µs: a wrap is counted when TIME_HIGH goes back (as the
// specification says), never on a TIME_LOW decrease alone.
#pragma once

#include <memory>

#include "events/event_decoder.h"

namespace neuropose::events {

std::unique_ptr<EventDecoder> MakeEvt3Decoder(const DecoderOptions& options = {});

}  // namespace neuropose::events
