// CSV / text events, one a line: "t,x,y,p" (t in microseconds, p 1 ON, 0 OFF; -1 is read as
// OFF). Reading: an optional header line first (any line with a letter in it), '#' comments,
// blank lines, spaces and tabs around fields, and fields separated by ',' or whitespace. A
// line that is not an event is INVALID_ARGUMENT naming its line and byte offset; a line
// longer than 4 KiB too. Writing: a "t,x,y,p" header, then one event a line; CSV has no place
// for triggers (they are counted in dropped_triggers()).
#pragma once

#include <memory>

#include "events/event_decoder.h"
#include "events/event_encoder.h"

namespace neuropose::events {

std::unique_ptr<EventDecoder> MakeCsvDecoder(const DecoderOptions& options = {});
std::unique_ptr<EventEncoder> MakeCsvEncoder(const EncoderOptions& options = {});

}  // namespace neuropose::events
