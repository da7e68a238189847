#include "backends/loihi2/spose_loihi2_executor.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "backends/loihi2/energy_model.h"
#include "base/status_macros.h"
#include "spose/event_driven_conv.h"
#include "spose/input_frames.h"
#include "spose/weight_quantization.h"

namespace neuropose::backends::loihi2 {
namespace {

// log2 of a positive power of two, or nullopt.
std::optional<int> ExactLog2(double x) {
  if (!(x > 0)) return std::nullopt;
  int e = 0;
  const double m = std::frexp(x, &e);  // x = m · 2^e, m in [0.5, 1)
  if (m != 0.5) return std::nullopt;
  return e - 1;
}

double MaxAbs(const std::vector<float>& values) {
  double m = 0;
  for (const float v : values) m = std::max(m, static_cast<double>(std::abs(v)));
  return m;
}

int32_t Wrap(int64_t value, int bits, int64_t& wraps) {
  const int64_t half = int64_t{1} << (bits - 1);
  if (value >= -half && value < half) return static_cast<int32_t>(value);
  ++wraps;
  const int64_t span = half << 1;
  int64_t wrapped = ((value + half) % span + span) % span - half;
  return static_cast<int32_t>(wrapped);
}

int32_t Saturate(int64_t value, int bits, int64_t& saturations) {
  const int64_t limit = (int64_t{1} << (bits - 1)) - 1;
  if (value > limit || value < -limit) {
    ++saturations;
    return static_cast<int32_t>(value > 0 ? limit : -limit);
  }
  return static_cast<int32_t>(value);
}

}  // namespace

absl::StatusOr<std::unique_ptr<SPoseLoihi2Executor>> SPoseLoihi2Executor::Create(
    const spose::SPoseNetwork& network, const HardwareProfile& profile) {
  std::unique_ptr<SPoseLoihi2Executor> executor(new SPoseLoihi2Executor(network, profile));
  RETURN_IF_ERROR(executor->Build());
  return executor;
}

absl::Status SPoseLoihi2Executor::Build() {
  if (network_.neuron != spose::Neuron::kIntegrateAndFire) {
    return absl::InvalidArgumentError(
        "loihi2 runs spiking networks: this SPose is the ReLU comparison network (cpu only)");
  }
  ASSIGN_OR_RETURN(SPoseChipReport report, MapSPose(network_, profile_));
  report_ = std::move(report);
  const std::optional<int> theta = ExactLog2(network_.threshold);
  const std::optional<int> scale = ExactLog2(network_.input_scale);
  if (!theta || !scale) {
    return absl::InvalidArgumentError(absl::StrCat(
        "loihi2 runs SPose with a power-of-two threshold and input scale; this network has ",
        network_.threshold, " and ", network_.input_scale));
  }
  theta_exponent_ = *theta;
  input_exponent_ = *scale;

  // The stem takes counts in units of the input scale; every other layer binary spikes.
  wiring_ = spose::WireNetwork<int32_t>(
      network_,
      [&](const spose::ConvLayer& conv, int h, int w) {
        return AddLayer(conv, h, w, &conv == &network_.stem ? input_exponent_ : 0);
      },
      [&](int index) {
        return std::pair{layers_[index].out_h, layers_[index].out_w};
      });
  if (network_.stem_max_pool) {
    pooled_.resize(static_cast<size_t>(wiring_.pooled_h) * wiring_.pooled_w *
                   network_.stem.out_channels);
  }
  const int features = layers_[wiring_.final].out_h * layers_[wiring_.final].out_w;
  const spose::SimccHeads& heads = network_.heads;
  head_x_ = MakeHead(heads.x_weights, heads.x_bias, heads.x_bins, features);
  head_y_ = MakeHead(heads.y_weights, heads.y_bias, heads.y_bins, features);
  return absl::OkStatus();
}

// A convolution on the integer datapath. `input_exponent`: the input payload's unit is
// 2^input_exponent (the stem's counts times the input scale; spikes are 1).
int SPoseLoihi2Executor::AddLayer(const spose::ConvLayer& conv, int in_h, int in_w,
                                  int input_exponent) {
  Layer& layer = layers_.emplace_back();
  layer.conv = &conv;
  layer.in_h = in_h;
  layer.in_w = in_w;
  layer.out_h = conv.OutputSize(in_h);
  layer.out_w = conv.OutputSize(in_w);
  const int weight_exponent = spose::WeightExponent(MaxAbs(conv.weights));
  const int e = weight_exponent + input_exponent;  // unit of one weight times one payload
  const int u = std::min(e, theta_exponent_);      // the state's unit
  const int shift = e - u;
  const int O = conv.out_channels;
  layer.scatter = spose::ScatterWeights<int32_t>(conv, [&](float weight) {
    return OnGrid(weight, weight_exponent, /*mantissa=*/true) * (int32_t{1} << shift);
  });
  for (const float b : conv.bias) layer.bias.push_back(OnGrid(b, u, /*mantissa=*/false));
  layer.threshold = int32_t{1} << (theta_exponent_ - u);
  const size_t outputs = static_cast<size_t>(layer.out_h) * layer.out_w * O;
  layer.v.resize(outputs);
  layer.spikes.resize(outputs);
  layer.activity.name = conv.name;
  layer.activity.neurons = static_cast<int64_t>(outputs);
  return static_cast<int>(layers_.size()) - 1;
}

SPoseLoihi2Executor::Head SPoseLoihi2Executor::MakeHead(const std::vector<float>& weights,
                                                        const std::vector<float>& bias, int bins,
                                                        int features) {
  Head head;
  head.exponent = spose::WeightExponent(MaxAbs(weights));
  head.weights = spose::TransposeHead<int32_t>(weights, bins, features, [&](float w) {
    return OnGrid(w, head.exponent, /*mantissa=*/true);
  });
  for (const float b : bias) head.bias.push_back(OnGrid(b, head.exponent, /*mantissa=*/false));
  return head;
}

int32_t SPoseLoihi2Executor::OnGrid(double value, int exponent, bool mantissa) {
  const double exact = value / std::ldexp(1.0, exponent);
  double rounded = std::nearbyint(exact);
  if (mantissa) {
    rounded = std::clamp(rounded, -std::ldexp(1.0, spose::kWeightBits - 1),
                         std::ldexp(1.0, spose::kWeightBits - 1) - 1);
  }
  requantized_ += rounded != exact;
  return static_cast<int32_t>(rounded);
}

// One step of a layer: the dendritic accumulator gathers every non-zero input's fan-out, then
// each neuron integrates it with its bias and fires.
void SPoseLoihi2Executor::Step(Layer& layer, const std::vector<int32_t>& input) {
  const spose::ConvLayer& conv = *layer.conv;
  const int O = conv.out_channels;
  current_.assign(static_cast<size_t>(layer.out_h) * layer.out_w * O, 0);
  layer.activity.input_size += static_cast<int64_t>(input.size());
  const int32_t* weights = layer.scatter.data();
  int64_t* accumulators = current_.data();
  int64_t taps = 0;
  layer.activity.input_active +=
      spose::ForEachActiveTap(conv, layer.in_h, layer.in_w, layer.out_h, layer.out_w, input.data(),
                              [&](int32_t payload, size_t weight_offset, size_t output_offset) {
                                const int32_t* w = weights + weight_offset;
                                int64_t* out = accumulators + output_offset;
                                for (int o = 0; o < O; ++o) out[o] += int64_t{payload} * w[o];
                                ++taps;
                              });
  layer.activity.synaptic_ops += taps * O;
  const DatapathProfile& d = profile_.datapath;
  for (size_t i = 0; i < current_.size(); ++i) {
    const int64_t a = Wrap(current_[i], d.accumulator_bits, wraps_);
    int64_t v = Saturate(int64_t{layer.v[i]} + a + layer.bias[i % static_cast<size_t>(O)],
                         d.state_bits, saturations_);
    const bool fire = v >= layer.threshold;
    if (fire) v -= layer.threshold;
    layer.v[i] = static_cast<int32_t>(v);
    layer.spikes[i] = fire ? 1 : 0;
    layer.activity.spikes += fire;
  }
}

// One frame through the heads: integrators of W s + b over the final layer's spikes, each in
// units of its own 2^e.
void SPoseLoihi2Executor::StepHeads(const std::vector<int32_t>& spikes,
                                    std::vector<int64_t>& x_state, std::vector<int64_t>& y_state,
                                    spose::LayerActivity& head_activity) {
  const spose::SimccHeads& heads = network_.heads;
  const int L = heads.landmarks;
  const int state_bits = profile_.datapath.state_bits;
  const size_t features = spikes.size() / static_cast<size_t>(L);
  for (int l = 0; l < L; ++l) {
    int64_t* x = x_state.data() + static_cast<size_t>(l) * heads.x_bins;
    int64_t* y = y_state.data() + static_cast<size_t>(l) * heads.y_bins;
    std::vector<int64_t> ax(head_x_.bias.begin(), head_x_.bias.end());
    std::vector<int64_t> ay(head_y_.bias.begin(), head_y_.bias.end());
    for (size_t f = 0; f < features; ++f) {
      if (spikes[f * static_cast<size_t>(L) + static_cast<size_t>(l)] == 0) continue;
      ++head_activity.input_active;
      const int32_t* wx = head_x_.weights.data() + f * static_cast<size_t>(heads.x_bins);
      const int32_t* wy = head_y_.weights.data() + f * static_cast<size_t>(heads.y_bins);
      for (int b = 0; b < heads.x_bins; ++b) ax[static_cast<size_t>(b)] += wx[b];
      for (int b = 0; b < heads.y_bins; ++b) ay[static_cast<size_t>(b)] += wy[b];
      head_activity.synaptic_ops += heads.x_bins + heads.y_bins;
    }
    for (int b = 0; b < heads.x_bins; ++b) {
      x[b] = Saturate(x[b] + ax[static_cast<size_t>(b)], state_bits, saturations_);
    }
    for (int b = 0; b < heads.y_bins; ++b) {
      y[b] = Saturate(y[b] + ay[static_cast<size_t>(b)], state_bits, saturations_);
    }
  }
  head_activity.input_size += static_cast<int64_t>(spikes.size());
}

// The stack's output once every frame has run: the heads' states as logits, the landmarks,
// per-layer activity, the work counts and the modeled chip figures.
spose::SPoseOutput SPoseLoihi2Executor::ReadOut(const events::EventStack& stack,
                                                const std::vector<int64_t>& x_state,
                                                const std::vector<int64_t>& y_state,
                                                const spose::LayerActivity& head_activity,
                                                int64_t relay_messages) const {
  const spose::SimccHeads& heads = network_.heads;
  spose::SPoseOutput output;
  output.x_logits.assign(x_state.size(), 0.f);
  output.y_logits.assign(y_state.size(), 0.f);
  for (size_t i = 0; i < x_state.size(); ++i) {
    output.x_logits[i] =
        static_cast<float>(std::ldexp(static_cast<double>(x_state[i]), head_x_.exponent));
  }
  for (size_t i = 0; i < y_state.size(); ++i) {
    output.y_logits[i] =
        static_cast<float>(std::ldexp(static_cast<double>(y_state[i]), head_y_.exponent));
  }
  for (const Layer& layer : layers_) {
    output.layers.push_back(layer.activity);
    output.work.synaptic_ops += layer.activity.synaptic_ops;
    output.work.spikes += layer.activity.spikes;
  }
  output.layers.push_back(head_activity);
  output.work.synaptic_ops += head_activity.synaptic_ops;
  output.work.spikes += relay_messages;
  // Pipelined: J frames through `depth` populations with one-step delays.
  output.work.time_steps = stack.frames + report_.depth - 1;
  output.work.neuron_updates_active = report_.neurons * stack.frames;
  output.work.neuron_updates_inactive = report_.neurons * (report_.depth - 1);
  output.landmarks = spose::DecodeSimcc(output.x_logits, output.y_logits, heads.landmarks,
                                        {heads.split_ratio, network_.input_pool});

  cost::ChipFigures chip = ModelCost(output.work, report_.mapping, profile_);
  chip.cores = report_.cores;
  chip.chips = report_.chips;
  chip.static_energy_j *= report_.chips;  // every chip the network spans idles along
  chip.saturations = saturations_;
  chip.wraps = wraps_;
  output.chip = std::move(chip);
  return output;
}

absl::StatusOr<spose::SPoseOutput> SPoseLoihi2Executor::Run(const events::EventStack& stack) {
  RETURN_IF_ERROR(spose::CheckStackFits(network_, stack));
  const int pool = network_.input_pool;
  for (Layer& layer : layers_) {
    std::fill(layer.v.begin(), layer.v.end(), 0);
    layer.activity = {layer.activity.name, layer.activity.neurons};
  }
  saturations_ = wraps_ = 0;
  const spose::SimccHeads& heads = network_.heads;
  const int L = heads.landmarks;
  std::vector<int64_t> x_state(static_cast<size_t>(L) * heads.x_bins, 0);
  std::vector<int64_t> y_state(static_cast<size_t>(L) * heads.y_bins, 0);
  spose::LayerActivity head_activity{"heads", int64_t{L} * (heads.x_bins + heads.y_bins)};
  int64_t relay_messages = 0;  // graded spikes of the max-pool and connect populations

  for (int j = 0; j < stack.frames; ++j) {
    // The frame's counts as graded input payloads (the input scale is in the stem's exponent).
    spose::PoolFrame(stack, j, pool, 1.0f, frame_);
    input_.resize(frame_.size());
    for (size_t i = 0; i < frame_.size(); ++i) {
      input_[i] = Saturate(static_cast<int64_t>(frame_[i]), profile_.datapath.spike_payload_bits,
                           saturations_);
    }
    Step(layers_[wiring_.stem], input_);
    const std::vector<int32_t>* activity = &layers_[wiring_.stem].spikes;
    if (network_.stem_max_pool) {
      const Layer& stem = layers_[wiring_.stem];
      spose::MaxPool3x3Stride2(stem.spikes.data(), stem.out_h, stem.out_w, stem.conv->out_channels,
                               pooled_.data());
      for (const int32_t s : pooled_) relay_messages += s != 0;
      activity = &pooled_;
    }
    activity = spose::StepSewBlocks(
        wiring_.blocks, activity, [&](int index, const std::vector<int32_t>& input) -> auto& {
          Step(layers_[index], input);
          return layers_[index].spikes;
        });
    for (const spose::SewBlockState<int32_t>& block : wiring_.blocks) {
      for (const int32_t v : block.out) relay_messages += v != 0;
    }
    Step(layers_[wiring_.final], *activity);
    StepHeads(layers_[wiring_.final].spikes, x_state, y_state, head_activity);
  }

  return ReadOut(stack, x_state, y_state, head_activity, relay_messages);
}

}  // namespace neuropose::backends::loihi2
