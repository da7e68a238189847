// Writers of Prophesee RAW EVT 2.0 and EVT 3.0 (header, then words; see evt2_decoder.h and
// evt3_decoder.h for the layouts). EVT 3.0 output is vectorized where neighbouring events in
// the input (same time, row and polarity, increasing x) allow it; TIME_HIGH words are
// emitted so that the decoder's wrap rule (TIME_HIGH going back) restores every time.
#pragma once

#include <memory>

#include "events/event_encoder.h"

namespace neuropose::events {

std::unique_ptr<EventEncoder> MakeEvt2Encoder(const EncoderOptions& options = {});
std::unique_ptr<EventEncoder> MakeEvt3Encoder(const EncoderOptions& options = {});

}  // namespace neuropose::events
