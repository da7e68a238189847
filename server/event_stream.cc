#include "server/event_stream.h"

#include <algorithm>
#include <filesystem>
#include <span>
#include <string_view>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "base/status_macros.h"
#include "events/raw_format.h"
#include "server/proto_convert.h"

namespace neuropose::server {

absl::StatusOr<ServedModels> LoadServedModels(const std::string& directory,
                                              std::vector<std::string>* unavailable) {
  ServedModels models;
  std::error_code error;
  if (!std::filesystem::is_directory(directory, error) && unavailable != nullptr) {
    // Said at start-up: an installed copy without its share/ folder serves no event input.
    unavailable->push_back(absl::StrCat("no models folder at ", directory,
                                        ": set models_dir or NEUROPOSE_MODELS_DIR"));
  }
  for (const std::string& name : pipeline::ListPoseModels(directory)) {
    absl::StatusOr<pipeline::PoseModel> model = pipeline::FindPoseModel(name, directory);
    if (absl::IsFailedPrecondition(model.status())) {
      if (unavailable != nullptr) unavailable->push_back(std::string(model.status().message()));
      continue;
    }
    if (!model.ok()) return model.status();
    models.emplace(name, pipeline::SPoseExecutorPool::Create(
                             std::make_shared<const pipeline::PoseModel>(*std::move(model))));
  }
  return models;
}

void EventStream::OnQuiet(const events::QuietStacks& run) {
  std::vector<Completed>& completed = completed_.completed;
  if (!completed.empty() && completed.back().stack == nullptr &&
      completed.back().last_index + 1 == run.first_index) {
    completed.back().last_index = run.last_index;
    completed.back().end_t_us = run.end_t_us;
  } else {
    completed.push_back({nullptr, run.first_index, run.last_index, run.start_t_us, run.end_t_us});
  }
}

void EventStream::OnStack(const events::EventStack& stack) {
  if (stack.events == 0) {
    OnQuiet({stack.index, stack.index, stack.start_t_us, stack.end_t_us});
    return;
  }
  if (copies_ >= kMaxStacksPerChunk) {
    ++completed_.dropped;
    return;
  }
  ++copies_;
  auto copy = std::make_shared<SparseStack>(stack);
  absl::StatusOr<std::unique_ptr<StackMemoryLedger::Charge>> charge =
      ledger_->Take(client_, held_, copy->bytes(), &completed_.budget_key);
  if (!charge.ok()) {
    ++completed_.over_budget;
    completed_.budget = charge.status();
    return;
  }
  copy->charge = *std::move(charge);
  completed_.completed.push_back(
      {std::move(copy), stack.index, stack.index, stack.start_t_us, stack.end_t_us});
}

absl::StatusOr<std::unique_ptr<EventStream>> EventStream::Create(const v1::EventChunk& first,
                                                                 const ServedModels& models,
                                                                 EventMemory memory,
                                                                 std::string client,
                                                                 const char** refused_by) {
  const auto found = models.find(first.model());
  if (found == models.end()) {
    std::vector<std::string> names;
    for (const auto& [name, served] : models) names.push_back(name);
    return absl::InvalidArgumentError(
        absl::StrCat("events.model: '", first.model().substr(0, 64), "' is not served",
                     names.empty() ? " (this daemon serves no models)"
                                   : absl::StrCat("; ListModels: ", absl::StrJoin(names, ", "))));
  }
  std::unique_ptr<EventStream> stream(new EventStream());
  stream->served_ = found->second;
  stream->held_ = memory.stacks->NewStream();
  stream->ledger_ = std::move(memory.stacks);
  stream->client_ = std::move(client);
  const pipeline::PoseModel& model = stream->model();
  events::StackOptions options;
  options.frame_us = model.frame_us;
  options.frames = model.spose.network.frames;
  options.stride = first.stride() == 0 ? 1 : static_cast<int>(std::min(first.stride(), 1000u));
  options.sensor = {model.sensor_width, model.sensor_height};
  RETURN_IF_ERROR(events::ValidateStackOptions(options));
  // Reserved before the stacker maps its frames: a refused chunk costs no mapping.
  absl::StatusOr<std::unique_ptr<StackMemoryLedger::Charge>> frames = memory.frames->Take(
      stream->client_, memory.frames->NewStream(), ReservedBytes(options), refused_by);
  if (!frames.ok()) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "events: no room for this stream's frames (model '", model.name, "', ", model.sensor_width,
        "x", model.sensor_height, "): ", frames.status().message()));
  }
  stream->frames_charge_ = *std::move(frames);
  EventStream* raw = stream.get();
  stream->stacker_ = std::make_unique<events::EventStacker>(
      options, [raw](const events::EventStack& stack) { raw->OnStack(stack); },
      [raw](const events::QuietStacks& run) { raw->OnQuiet(run); });
  return stream;
}

int64_t EventStream::ReservedBytes(const events::StackOptions& options) {
  return events::EventStacker::MaxMemoryBytes(options) +
         static_cast<int64_t>(kKeptPackedEvents * sizeof(events::CdEvent) + kMaxHeaderWait);
}

absl::StatusOr<EventStream::Fed> EventStream::Feed(const v1::EventChunk& chunk) {
  if (!failed_.ok()) return failed_;
  if (!chunk.model().empty() && chunk.model() != model().name) {
    return absl::InvalidArgumentError(absl::StrCat("events.model: this stream's model is '",
                                                   model().name, "'; open a new stream for '",
                                                   chunk.model().substr(0, 64), "'"));
  }
  completed_ = Fed();
  copies_ = 0;
  const int64_t late_before = stacker_->stats().late_events;
  const int64_t events_before = stacker_->stats().events;
  if (chunk.has_packed()) {
    const v1::PackedEvents& p = chunk.packed();
    const int n = p.t_us_size();
    if (p.x_size() != n || p.y_size() != n || p.on_size() != n) {
      return absl::InvalidArgumentError(
          absl::StrCat("events.packed: t_us, x, y and on need one entry per event (", n, ", ",
                       p.x_size(), ", ", p.y_size(), ", ", p.on_size(), ")"));
    }
    packed_.resize(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
      // Coordinates past 16 bits are off any sensor: the stacker drops and counts them.
      packed_[static_cast<size_t>(i)] = {
          .t_us = p.t_us(i),
          .x = static_cast<uint16_t>(std::min<uint32_t>(p.x(i), 0xffff)),
          .y = static_cast<uint16_t>(std::min<uint32_t>(p.y(i), 0xffff)),
          .polarity = static_cast<uint8_t>(p.on(i) ? 1 : 0)};
    }
    stacker_->OnEvents(packed_);
    if (packed_.capacity() > kKeptPackedEvents) {
      packed_.clear();
      packed_.shrink_to_fit();
    }
  } else if (chunk.has_raw()) {
    std::string_view bytes = chunk.raw();
    if (decoder_ == nullptr) {
      // The header's first line names the format; it may come split over chunks ("split
      // anywhere"), so the bytes wait here, up to a bound, until it is whole.
      // Only the new bytes are searched: a header sent a byte a chunk costs linear work.
      const bool line_ends = bytes.find('\n') != std::string_view::npos;
      header_.append(bytes);
      // A header line starts with '%': anything else is refused at once, not waited for.
      if (!line_ends && (header_.empty() || header_[0] == '%')) {
        if (header_.size() <= kMaxHeaderWait) return std::move(completed_);
        failed_ = absl::InvalidArgumentError(
            absl::StrCat("events.raw: no header line in the stream's first ", header_.size(),
                         " bytes; RAW input starts with a '% evt 2.0' or '% evt 3.0' line"));
        header_ = std::string();  // a failed stream keeps nothing
        return failed_;
      }
      bytes = header_;
      absl::StatusOr<events::EventFormat> format =
          events::RawFormatFromPrefix(absl::string_view(bytes.data(), bytes.size()));
      if (!format.ok()) {
        failed_ = absl::InvalidArgumentError(absl::StrCat(
            "events.raw: the stream's first RAW chunk must start with the whole format line of "
            "an EVT 2.0 or 3.0 header: ",
            format.status().message()));
        header_ = std::string();
        return failed_;
      }
      events::DecoderOptions options;
      options.sensor = {model().sensor_width, model().sensor_height};
      decoder_ = events::MakeDecoder(*format, options);
    }
    const absl::Status fed = decoder_->Feed(
        std::span(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()), *stacker_);
    header_.clear();
    header_.shrink_to_fit();
    if (!fed.ok()) {
      failed_ = absl::InvalidArgumentError(absl::StrCat(
          "events.raw: ", fed.message(), "; this stream's events are lost from here on"));
      return failed_;
    }
  } else {
    return absl::InvalidArgumentError("events: a chunk needs raw bytes or packed events");
  }
  completed_.late_events = stacker_->stats().late_events - late_before;
  completed_.chunk_events = stacker_->stats().events - events_before;
  return std::move(completed_);
}

backends::FrontStage MakeSPoseFrontStage(std::shared_ptr<StackJobState> state,
                                         double cpu_power_per_core_w) {
  return [state = std::move(state), cpu_power_per_core_w](
             const std::string& pool) -> absl::StatusOr<backends::FrontStageResult> {
    const double cpu_start = backends::ThreadCpuSeconds();
    const backends::Stopwatch watch;
    ASSIGN_OR_RETURN(pipeline::SPoseExecutorPool::Lease executor, state->served->Acquire(pool));
    // Dense only here, on the worker, in a buffer each worker thread keeps (allocating and
    // freeing tens of MB per stack made every job page-fault and take the process's mmap lock).
    thread_local events::ZeroedFloats dense;
    absl::StatusOr<spose::SPoseOutput> output = executor->Run(state->stack->Dense(dense));
    state->stack->Clear(dense);
    if (!output.ok()) return output.status();
    state->spose_ms = watch.ElapsedMs();
    state->spose_backend = std::string(executor->name());
    state->output = *std::move(output);
    backends::FrontStageResult result;
    if (state->output.chip) {
      const cost::ChipFigures& chip = *state->output.chip;
      state->spose_energy = {.joules = chip.dynamic_energy_j + chip.static_energy_j,
                             .source = "modeled",
                             .detail = absl::StrFormat(
                                 "SPose: chip dynamic + static energy over %d chip(s), profile %s",
                                 chip.chips, chip.profile)};
      result.modeled_energy = state->spose_energy;
    } else {
      const double cpu_s = backends::ThreadCpuSeconds() - cpu_start;
      state->spose_energy = {
          .joules = cpu_s * cpu_power_per_core_w,
          .source = "modeled",
          .detail = absl::StrFormat("SPose: worker thread CPU time %.3f ms x %.1f W per core",
                                    cpu_s * 1e3, cpu_power_per_core_w)};
    }
    ASSIGN_OR_RETURN(pipeline::LandmarkProblem problem,
                     pipeline::StackProblem(state->served->model(), state->output.landmarks,
                                            state->options, state->stack->info().index));
    state->used = std::move(problem.used);
    result.problem = std::move(problem.problem);
    return result;
  };
}

void FillStackResult(const StackJobState& state, v1::PoseResult& out) {
  if (state.spose_backend.empty()) return;  // SPose did not run
  v1::SPoseFigures& f = *out.mutable_spose();
  for (const spose::DecodedLandmark& l : state.output.landmarks) {
    f.add_points2d(l.point.x());
    f.add_points2d(l.point.y());
    f.add_confidence(l.confidence);
  }
  for (const int u : state.used) f.add_used(static_cast<uint32_t>(u));
  f.set_compute_ms(state.spose_ms);
  const cost::WorkCounts& w = state.output.work;
  f.set_synaptic_ops(static_cast<uint64_t>(w.synaptic_ops));
  f.set_spikes(static_cast<uint64_t>(w.spikes));
  f.set_neuron_updates(static_cast<uint64_t>(w.neuron_updates_active + w.neuron_updates_inactive));
  EnergyToProto(state.spose_energy, *f.mutable_energy());
  if (state.output.chip) {
    ChipFiguresToProto(*state.output.chip, *f.mutable_chip());
    f.set_chips(static_cast<uint32_t>(state.output.chip->chips));
  }
}

}  // namespace neuropose::server
