// What an SPose executor does with one event stack, and what it reports.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "cost/figures.h"
#include "cost/work_counts.h"
#include "events/event_stack.h"
#include "spose/simcc.h"

namespace neuropose::spose {

// One weight layer's activity over a stack (all J frames).
struct LayerActivity {
  std::string name;
  int64_t neurons = 0;       // output neurons (per frame)
  int64_t input_active = 0;  // non-zero inputs summed over frames (spikes, or input pixels)
  int64_t input_size = 0;    // inputs per frame × frames: sparsity = input_active / input_size
  int64_t spikes = 0;        // output spikes (0 for the heads, which integrate)
  int64_t synaptic_ops = 0;  // weight accumulations done
};

struct SPoseOutput {
  // The last frame's logits, [landmarks][x_bins] and [landmarks][y_bins].
  std::vector<float> x_logits;
  std::vector<float> y_logits;
  std::vector<DecodedLandmark> landmarks;
  std::vector<LayerActivity> layers;
  // Totals over the stack: time_steps = J, synaptic_ops and spikes summed, every neuron
  // updated every step (neuron_updates_active).
  cost::WorkCounts work;
  std::optional<cost::ChipFigures> chip;  // executors that model a chip (loihi2)
};

class SPoseExecutor {
 public:
  virtual ~SPoseExecutor() = default;
  virtual std::string_view name() const = 0;
  // INVALID_ARGUMENT when the stack's size or frame count does not match the network.
  virtual absl::StatusOr<SPoseOutput> Run(const events::EventStack& stack) = 0;
};

}  // namespace neuropose::spose
