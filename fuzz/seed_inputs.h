// Inputs for the event-reader fuzzers made by our own encoders: the seed corpora
// (make_fuzz_seeds) and the CTest replay (replay_main.cc) use the same ones.
#pragma once

#include <string>
#include <vector>

#include "events/event_decoder.h"

namespace neuropose::fuzz {

// Small, deterministic streams in `format`: a few synthetic scenes (rows of neighbouring
// events that EVT 3.0 vectorizes, scattered events, triggers, times that go back within a
// TIME_HIGH step, time wraps), with and without a sensor size in the header; CSV also in
// its other spellings (comments, whitespace separators, -1 polarity); AEDAT 4 in each
// compression, and one file by hand with every part (other streams, trigger types, skipped
// events, a data table).
std::vector<std::string> EncodedSamples(events::EventFormat format);

// The first `max_bytes` of the file at `path` (all of a shorter one), "" when it cannot be
// read.
std::string FileHead(const std::string& path, size_t max_bytes);

}  // namespace neuropose::fuzz
