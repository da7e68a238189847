#include "fuzz/api_script.h"

#include <cfloat>
#include <cmath>
#include <limits>
#include <memory>
#include <set>

#include "absl/strings/str_cat.h"
#include "eval/instances.h"
#include "events/event_encoder.h"
#include "fuzz/fuzz_bytes.h"
#include "neuropose/v1/pose_service.pb.h"
#include "proto/correspondences.h"

namespace neuropose::fuzz {
namespace {

struct Sensor {
  int width;
  int height;
};

const Sensor& ModelSensor() {
  static const Sensor sensor{kFuzzSensorWidth, kFuzzSensorHeight};
  return sensor;
}

// Values that break naive arithmetic, and once in a while any double at all.
double SpecialDouble(FuzzBytes& in) {
  static constexpr double kValues[] = {
      std::numeric_limits<double>::quiet_NaN(),
      std::numeric_limits<double>::infinity(),
      -std::numeric_limits<double>::infinity(),
      0.0,
      -0.0,
      1e300,
      -1e300,
      DBL_MAX,
      5e-324,
      1e9,
      -1e9,
      1e13,
      1.0,
      -1.0,
      320.0,
  };
  const uint32_t pick = in.Below(std::size(kValues) + 1);
  return pick < std::size(kValues) ? kValues[pick] : in.AnyDouble();
}

uint32_t SpecialCount(FuzzBytes& in, uint32_t usual) {
  switch (in.Below(6)) {
    case 0:
      return 0;
    case 1:
      return std::numeric_limits<uint32_t>::max();
    case 2:
      return uint32_t{1} << 31;
    case 3:
      return static_cast<uint32_t>(in.Bits64());
    default:
      return usual;
  }
}

// A name a client might send: the real ones, an unknown one, or bytes (maybe not UTF-8, which
// makes the whole message undecodable for proto3).
std::string Name(FuzzBytes& in, std::initializer_list<const char*> real) {
  const uint32_t pick = in.Below(static_cast<uint32_t>(real.size()) + 3);
  if (pick < real.size()) return *(real.begin() + pick);
  if (pick == real.size()) return "nope";
  if (pick == real.size() + 1) return "";
  return in.Bytes(12);
}

void FillOptions(FuzzBytes& in, v1::SolveOptions& options) {
  options.set_backend(
      Name(in, {"any", "cpu", "loihi2", "opencv-epnp", "opencv-lm", "any", "cpu", "loihi2"}));
  options.set_priority(in.OneIn(8) ? SpecialCount(in, 1) : in.Below(4));
  options.set_fallback_to_cpu(in.OneIn(3));
  options.set_seed(in.OneIn(4) ? in.Bits64() : in.Byte());
}

// A real problem (random cube, 30% outliers) with up to three things broken.
v1::SolveRequest MakeRequest(FuzzBytes& in, int index) {
  v1::SolveRequest request;
  request.set_id(in.OneIn(8) ? in.Bytes(16) : absl::StrCat("r", index));
  FillOptions(in, *request.mutable_options());
  const int n = in.OneIn(8) ? static_cast<int>(in.Below(6)) : 6 + static_cast<int>(in.Below(40));
  const uint64_t seed = in.Byte();
  if (n == 0) return request;  // no input at all
  const eval::PnPInstance instance = eval::RandomCubeInstances(n, 1, seed).front();
  v1::Correspondences& c = *request.mutable_correspondences() =
      CorrespondencesFromProblem(instance.problem);
  const int mutations = static_cast<int>(in.Below(4));
  for (int m = 0; m < mutations; ++m) {
    switch (in.Below(11)) {
      case 0:
        if (c.points2d_size() > 0) {
          c.set_points2d(static_cast<int>(in.Below(c.points2d_size())), SpecialDouble(in));
        }
        break;
      case 1:
        if (c.points3d_size() > 0) {
          c.set_points3d(static_cast<int>(in.Below(c.points3d_size())), SpecialDouble(in));
        }
        break;
      case 2:  // counts that do not match
        if (in.OneIn(2)) {
          if (c.points2d_size() > 0) c.mutable_points2d()->RemoveLast();
        } else if (c.points3d_size() > 0) {
          c.mutable_points3d()->RemoveLast();
        }
        break;
      case 3: {
        const int k = static_cast<int>(in.Below(12));
        c.mutable_camera()->mutable_k()->Resize(k, 0.0);
        break;
      }
      case 4:
        if (c.camera().k_size() > 0) {
          c.mutable_camera()->set_k(static_cast<int>(in.Below(c.camera().k_size())),
                                    SpecialDouble(in));
        }
        break;
      case 5: {
        const int d = static_cast<int>(in.Below(16));
        c.mutable_camera()->clear_distortion();
        for (int i = 0; i < d; ++i) {
          c.mutable_camera()->add_distortion(in.OneIn(2) ? SpecialDouble(in)
                                                         : (in.Byte() - 128) / 1024.0);
        }
        break;
      }
      case 6:
        c.mutable_camera()->set_width(SpecialCount(in, 640));
        c.mutable_camera()->set_height(SpecialCount(in, 480));
        break;
      case 7:
        c.set_threshold_px(SpecialDouble(in));
        break;
      case 8:  // every image point the same
        for (int i = 2; i + 1 < c.points2d_size(); i += 2) {
          c.set_points2d(i, c.points2d(0));
          c.set_points2d(i + 1, c.points2d(1));
        }
        break;
      case 9: {  // the object scaled
        const double scale = SpecialDouble(in);
        for (int i = 0; i < c.points3d_size(); ++i) c.set_points3d(i, c.points3d(i) * scale);
        break;
      }
      default: {  // one gross outlier
        const int i = 2 * static_cast<int>(in.Below(c.points2d_size() / 2 + 1));
        if (i + 1 < c.points2d_size()) c.set_points2d(i, c.points2d(i) + 1e6);
        break;
      }
    }
  }
  return request;
}

// t + d without overflow (the script's own arithmetic must stay defined under UBSan).
int64_t SaturatingAdd(int64_t t, int64_t d) {
  int64_t sum;
  if (!__builtin_add_overflow(t, d, &sum)) return sum;
  return d > 0 ? std::numeric_limits<int64_t>::max() : std::numeric_limits<int64_t>::min();
}

// Times as a hostile client picks them, from the previous one.
int64_t NextTime(FuzzBytes& in, int64_t t) {
  switch (in.Below(12)) {
    case 0:
      return std::numeric_limits<int64_t>::max();
    case 1:
      return std::numeric_limits<int64_t>::min();
    case 2:
      return SaturatingAdd(t, -static_cast<int64_t>(in.Below(1'000'000)));  // back
    case 3:
      return static_cast<int64_t>(in.Bits64());  // anywhere
    case 4:
      return SaturatingAdd(t, static_cast<int64_t>(in.Bits64() >> 1));  // ahead, up to 2^63
    default:
      return SaturatingAdd(t, in.Below(20'000));  // a camera's pace
  }
}

// One stream's event state as the script builds it: the time of its last packed event and the
// RAW bytes not yet sent.
struct EventScript {
  bool first_chunk_sent = false;
  bool raw = false;
  bool raw_started = false;
  std::string raw_pending;
  int64_t t = 0;
};

void PackedEventsInto(FuzzBytes& in, EventScript& state, v1::PackedEvents& packed) {
  const Sensor& sensor = ModelSensor();
  if (in.OneIn(24)) {
    // A burst: many events at a camera's pace from a few bytes (memory budgets, many stacks).
    // At most 200,000: with 10-byte times that is under the 4 MiB message limit.
    const int n = 1000 * (1 + static_cast<int>(in.Below(200)));
    const int64_t step = 1 + in.Below(200);
    for (int64_t i = 0; i < n; ++i) {
      state.t = SaturatingAdd(state.t, step);
      packed.add_t_us(state.t);
      packed.add_x(static_cast<uint32_t>((i * 7919) % sensor.width));
      packed.add_y(static_cast<uint32_t>((i * 104729) % sensor.height));
      packed.add_on(i % 2 == 0);
    }
    return;
  }
  const int n = static_cast<int>(in.Below(64));
  for (int i = 0; i < n; ++i) {
    state.t = NextTime(in, state.t);
    packed.add_t_us(state.t);
    packed.add_x(in.OneIn(8) ? static_cast<uint32_t>(in.Bits64())
                             : in.Below(static_cast<uint32_t>(sensor.width)));
    packed.add_y(in.OneIn(8) ? static_cast<uint32_t>(in.Bits64())
                             : in.Below(static_cast<uint32_t>(sensor.height)));
    packed.add_on(in.OneIn(2));
  }
  if (n > 0 && in.OneIn(16)) packed.mutable_x()->RemoveLast();  // lengths that differ
}

// A real RAW recording (EVT 3.0 or 2.0, this sensor or another), or bytes that are not one.
std::string RawRecording(FuzzBytes& in) {
  const Sensor& sensor = ModelSensor();
  const uint32_t kind = in.Below(6);
  if (kind == 5) return in.Bytes(512);  // no header
  const events::EventFormat format =
      kind == 3 ? events::EventFormat::kEvt2 : events::EventFormat::kEvt3;
  const events::SensorSize size =
      kind == 4 ? events::SensorSize{640, 480} : events::SensorSize{sensor.width, sensor.height};
  std::unique_ptr<events::EventEncoder> encoder = events::MakeEncoder(format, {.sensor = size});
  std::vector<events::CdEvent> cd;
  int64_t t = in.Below(1'000'000);
  const int n = static_cast<int>(in.Below(400));
  for (int i = 0; i < n; ++i) {
    t += in.OneIn(32) ? static_cast<int64_t>(in.Below(1u << 24)) : in.Below(3000);
    cd.push_back({t, static_cast<uint16_t>(in.Below(static_cast<uint32_t>(size.width))),
                  static_cast<uint16_t>(in.Below(static_cast<uint32_t>(size.height))),
                  static_cast<uint8_t>(in.Below(2))});
  }
  std::string bytes;
  if (!encoder->AddEvents(cd, bytes).ok() || !encoder->Finish(bytes).ok()) bytes.clear();
  return bytes;
}

v1::EventChunk MakeChunk(FuzzBytes& in, EventScript& state) {
  v1::EventChunk chunk;
  if (!state.first_chunk_sent) {
    const uint32_t pick = in.Below(8);
    chunk.set_model(pick == 0 ? "" : pick == 1 ? "nope" : kFuzzModel);
    chunk.set_stride(in.OneIn(8) ? SpecialCount(in, 3) : in.Below(12));
    FillOptions(in, *chunk.mutable_options());
    state.raw = in.OneIn(3);
    state.first_chunk_sent = true;
  } else if (in.OneIn(10)) {
    chunk.set_model(kFuzzModel);  // a later chunk naming the model again
  }
  const bool raw = in.OneIn(10) ? !state.raw : state.raw;
  if (!raw) {
    PackedEventsInto(in, state, *chunk.mutable_packed());
    return chunk;
  }
  if (!state.raw_started) {
    state.raw_pending = RawRecording(in);
    state.raw_started = true;
  }
  // The next piece, split anywhere (the header too), then maybe fuzz words after it.
  const size_t take = in.OneIn(4) ? state.raw_pending.size()
                                  : in.Below(static_cast<uint32_t>(state.raw_pending.size()) + 1);
  std::string piece = state.raw_pending.substr(0, take);
  state.raw_pending.erase(0, take);
  if (in.OneIn(3)) piece += in.Bytes(128);
  chunk.set_raw(std::move(piece));
  return chunk;
}

// Flips, inserts or deletes a few bytes.
void Mutate(FuzzBytes& in, std::string& bytes) {
  const int edits = 1 + static_cast<int>(in.Below(4));
  for (int e = 0; e < edits; ++e) {
    const size_t at = in.Below(static_cast<uint32_t>(bytes.size()) + 1);
    switch (in.Below(3)) {
      case 0:
        if (at < bytes.size()) bytes[at] = static_cast<char>(in.Byte());
        break;
      case 1:
        bytes.insert(at, 1, static_cast<char>(in.Byte()));
        break;
      default:
        if (at < bytes.size()) bytes.erase(at, 1 + in.Below(8));
        break;
    }
  }
}

std::string AppendVarintField1(std::string bytes, uint64_t value) {
  bytes.push_back(0x08);  // field 1, varint: a later value of a field wins
  do {
    const auto low = static_cast<uint8_t>(value & 0x7f);
    value >>= 7;
    bytes.push_back(static_cast<char>(value != 0 ? low | 0x80 : low));
  } while (value != 0);
  return bytes;
}

std::vector<std::string> StreamFrames(FuzzBytes& in) {
  std::vector<std::string> frames;
  EventScript events;
  const int n = static_cast<int>(in.Below(9));
  uint64_t sequence = in.OneIn(4) ? in.Bits64() >> 1 : 0;
  // Sequences go up, sometimes back or anywhere (refused in band), but no two frames share
  // one, so that every answer can be told apart by its sequence.
  std::set<uint64_t> used;
  const auto unused = [&](uint64_t s) {
    while (used.contains(s)) ++s;
    return s;
  };
  for (int i = 0; i < n; ++i) {
    if (in.OneIn(10)) {
      sequence = in.OneIn(2) ? in.Bits64() : sequence - in.Below(3);
    } else {
      sequence += 1 + in.Below(2);
    }
    sequence = unused(sequence);
    v1::PoseFrame frame;
    frame.set_sequence(sequence);
    std::string bytes;
    const uint32_t kind = in.Below(16);
    if (kind <= 4) {
      *frame.mutable_request() = MakeRequest(in, i);
    } else if (kind <= 11) {
      *frame.mutable_events() = MakeChunk(in, events);
    } else if (kind == 12) {
      *frame.mutable_request() = MakeRequest(in, i);
      *frame.mutable_events() = MakeChunk(in, events);
    } else if (kind == 13) {
      bytes = in.Bytes(64);  // whatever the bytes say
    }
    // kind 15: neither input.
    if (kind != 13) bytes = frame.SerializeAsString();
    if (kind == 14) {
      *frame.mutable_request() = MakeRequest(in, i);
      bytes = frame.SerializeAsString();
      Mutate(in, bytes);
    }
    v1::PoseFrame parsed;
    if (parsed.ParseFromString(bytes)) {
      if (used.contains(parsed.sequence())) {
        bytes = AppendVarintField1(std::move(bytes), unused(parsed.sequence()));
        parsed.ParseFromString(bytes);
      }
      used.insert(parsed.sequence());
    }
    frames.push_back(std::move(bytes));
  }
  return frames;
}

}  // namespace

const char* MethodName(ApiMethod method) {
  switch (method) {
    case ApiMethod::kSolvePnP:
      return "SolvePnP";
    case ApiMethod::kStreamPoses:
      return "StreamPoses";
    case ApiMethod::kListBackends:
      return "ListBackends";
    case ApiMethod::kListModels:
      return "ListModels";
  }
  return "?";
}

std::vector<ApiCall> ApiScriptFromBytes(std::span<const uint8_t> data) {
  FuzzBytes in(data);
  std::vector<ApiCall> calls(1 + in.Below(3));
  for (size_t c = 0; c < calls.size(); ++c) {
    ApiCall& call = calls[c];
    const uint32_t method = in.Below(10);
    call.method = method <= 2   ? ApiMethod::kSolvePnP
                  : method <= 7 ? ApiMethod::kStreamPoses
                  : method == 8 ? ApiMethod::kListBackends
                                : ApiMethod::kListModels;
    // gRPC clients refuse header values outside printable ASCII, so no client can send them.
    call.client = Name(in, {"robot-a", "robot-b"});
    std::erase_if(call.client, [](char ch) { return ch < 0x20 || ch > 0x7e; });
    call.deadline_ms = in.OneIn(10) ? 1 + static_cast<int>(in.Below(50)) : 0;
    switch (call.method) {
      case ApiMethod::kSolvePnP: {
        const uint32_t kind = in.Below(8);
        std::string bytes = kind == 6 ? in.Bytes(96) : MakeRequest(in, 0).SerializeAsString();
        if (kind == 7) Mutate(in, bytes);
        call.messages.push_back(std::move(bytes));
        break;
      }
      case ApiMethod::kStreamPoses:
        call.messages = StreamFrames(in);
        call.cancel_after =
            in.OneIn(8)
                ? static_cast<int>(in.Below(static_cast<uint32_t>(call.messages.size()) + 1))
                : -1;
        call.half_close = !in.OneIn(8);
        break;
      case ApiMethod::kListBackends:
      case ApiMethod::kListModels:
        call.messages.push_back(in.OneIn(4) ? in.Bytes(8) : "");
        break;
    }
  }
  return calls;
}

}  // namespace neuropose::fuzz
