#include "backends/cpu/spose_cpu_executor.h"

#include <algorithm>

#include <Eigen/Core>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "spose/event_driven_conv.h"
#include "spose/input_frames.h"

namespace neuropose::backends::cpu {

using spose::ConvLayer;

SPoseCpuExecutor::SPoseCpuExecutor(const spose::SPoseNetwork& network, ConvMode mode)
    : network_(network), mode_(mode) {
  wiring_ = spose::WireNetwork<float>(
      network, [&](const ConvLayer& conv, int h, int w) { return AddLayer(conv, h, w); },
      [&](int index) {
        return std::pair{layers_[index].out_h, layers_[index].out_w};
      });
  if (network.stem_max_pool) {
    pooled_.resize(static_cast<size_t>(wiring_.pooled_h) * wiring_.pooled_w *
                   network.stem.out_channels);
  }
  // Heads transposed so that one feature's weights to every bin are contiguous.
  const spose::SimccHeads& heads = network.heads;
  const int features = layers_[wiring_.final].out_h * layers_[wiring_.final].out_w;
  const auto same = [](float w) { return w; };
  head_x_ = spose::TransposeHead<float>(heads.x_weights, heads.x_bins, features, same);
  head_y_ = spose::TransposeHead<float>(heads.y_weights, heads.y_bins, features, same);
}

int SPoseCpuExecutor::AddLayer(const ConvLayer& conv, int in_h, int in_w) {
  Layer& layer = layers_.emplace_back();
  layer.conv = &conv;
  layer.in_h = in_h;
  layer.in_w = in_w;
  layer.out_h = conv.OutputSize(in_h);
  layer.out_w = conv.OutputSize(in_w);
  const int O = conv.out_channels;
  layer.scatter_weights = spose::ScatterWeights<float>(conv, [](float w) { return w; });
  const size_t outputs = static_cast<size_t>(layer.out_h) * layer.out_w * O;
  layer.potential.resize(outputs);
  layer.spikes.resize(outputs);
  layer.activity.name = conv.name;
  layer.activity.neurons = static_cast<int64_t>(outputs);
  return static_cast<int>(layers_.size()) - 1;
}

void SPoseCpuExecutor::Accumulate(Layer& layer, const std::vector<float>& input,
                                  std::vector<float>& current) {
  const ConvLayer& conv = *layer.conv;
  const int k = conv.kernel, s = conv.stride, pad = conv.padding;
  const int C = conv.in_channels, O = conv.out_channels;
  const int OH = layer.out_h, OW = layer.out_w;
  current.resize(static_cast<size_t>(OH) * OW * O);
  for (size_t i = 0; i < current.size(); i += static_cast<size_t>(O)) {
    std::copy(conv.bias.begin(), conv.bias.end(), current.begin() + static_cast<std::ptrdiff_t>(i));
  }
  layer.activity.input_size += static_cast<int64_t>(input.size());
  if (mode_ == ConvMode::kDenseIm2col) {
    // im2col: one row per output pixel, columns (ky, kx, c) as the weights are stored.
    const int K = k * k * C;
    columns_.assign(static_cast<size_t>(OH) * OW * K, 0.f);
    for (int oy = 0; oy < OH; ++oy) {
      for (int ox = 0; ox < OW; ++ox) {
        float* row = columns_.data() + (static_cast<size_t>(oy) * OW + ox) * K;
        for (int ky = 0; ky < k; ++ky) {
          const int iy = oy * s - pad + ky;
          if (iy < 0 || iy >= layer.in_h) continue;
          for (int kx = 0; kx < k; ++kx) {
            const int ix = ox * s - pad + kx;
            if (ix < 0 || ix >= layer.in_w) continue;
            std::copy_n(input.data() + (static_cast<size_t>(iy) * layer.in_w + ix) * C, C,
                        row + (ky * k + kx) * C);
          }
        }
      }
    }
    using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const Eigen::Map<const RowMajor> cols(columns_.data(), static_cast<Eigen::Index>(OH) * OW, K);
    const Eigen::Map<const RowMajor> weights(conv.weights.data(), O, K);
    Eigen::Map<RowMajor> out(current.data(), static_cast<Eigen::Index>(OH) * OW, O);
    out.noalias() += cols * weights.transpose();
    layer.activity.synaptic_ops += static_cast<int64_t>(OH) * OW * O * K;
    for (const float v : input) layer.activity.input_active += v != 0;
    return;
  }
  // Event-driven: each non-zero input adds its (scaled) fan-out to the outputs it reaches.
  const float* weights = layer.scatter_weights.data();
  float* outputs = current.data();
  int64_t taps = 0;
  layer.activity.input_active +=
      spose::ForEachActiveTap(conv, layer.in_h, layer.in_w, OH, OW, input.data(),
                              [&](float value, size_t weight_offset, size_t output_offset) {
                                const float* w = weights + weight_offset;
                                float* out = outputs + output_offset;
                                for (int o = 0; o < O; ++o) out[o] += value * w[o];
                                ++taps;
                              });
  layer.activity.synaptic_ops += taps * O;
}

void SPoseCpuExecutor::Step(Layer& layer, const std::vector<float>& input) {
  Accumulate(layer, input, current_);
  if (network_.neuron == spose::Neuron::kRelu) {
    for (size_t i = 0; i < current_.size(); ++i) layer.spikes[i] = std::max(current_[i], 0.f);
    return;
  }
  const float threshold = network_.threshold;
  for (size_t i = 0; i < current_.size(); ++i) {
    float v = layer.potential[i] + current_[i];
    const bool fire = v >= threshold;
    if (fire) v -= threshold;
    layer.potential[i] = v;
    layer.spikes[i] = fire ? 1.f : 0.f;
    layer.activity.spikes += fire;
  }
}

void SPoseCpuExecutor::MaxPool(const Layer& stem) {
  spose::MaxPool3x3Stride2(stem.spikes.data(), stem.out_h, stem.out_w, stem.conv->out_channels,
                           pooled_.data());
}

absl::StatusOr<spose::SPoseOutput> SPoseCpuExecutor::Run(const events::EventStack& stack) {
  RETURN_IF_ERROR(spose::CheckStackFits(network_, stack));
  const int pool = network_.input_pool;
  for (Layer& layer : layers_) {
    std::fill(layer.potential.begin(), layer.potential.end(), 0.f);
    layer.activity = {layer.activity.name, layer.activity.neurons};
  }
  const spose::SimccHeads& heads = network_.heads;
  spose::SPoseOutput output;
  output.x_logits.assign(static_cast<size_t>(heads.landmarks) * heads.x_bins, 0.f);
  output.y_logits.assign(static_cast<size_t>(heads.landmarks) * heads.y_bins, 0.f);
  spose::LayerActivity head_activity{"heads",
                                     int64_t{heads.landmarks} * (heads.x_bins + heads.y_bins)};

  const bool relu = network_.neuron == spose::Neuron::kRelu;
  const int steps = relu ? 1 : stack.frames;
  for (int j = 0; j < steps; ++j) {
    spose::PoolFrame(stack, j, pool, network_.input_scale, input_);
    for (int f = 1; relu && f < stack.frames; ++f) {
      spose::PoolFrame(stack, f, pool, network_.input_scale, frame_);
      for (size_t i = 0; i < input_.size(); ++i) input_[i] += frame_[i];
    }
    Step(layers_[wiring_.stem], input_);
    const std::vector<float>* activity = &layers_[wiring_.stem].spikes;
    if (network_.stem_max_pool) {
      MaxPool(layers_[wiring_.stem]);
      activity = &pooled_;
    }
    activity = spose::StepSewBlocks(
        wiring_.blocks, activity, [&](int index, const std::vector<float>& input) -> auto& {
          Step(layers_[index], input);
          return layers_[index].spikes;
        });
    Step(layers_[wiring_.final], *activity);
    // Heads: integrate W s + b over the frames (s binary spikes, or ReLU activations).
    const std::vector<float>& spikes = layers_[wiring_.final].spikes;
    const int L = heads.landmarks;
    const size_t features = spikes.size() / static_cast<size_t>(L);
    for (int l = 0; l < L; ++l) {
      float* x = output.x_logits.data() + static_cast<size_t>(l) * heads.x_bins;
      float* y = output.y_logits.data() + static_cast<size_t>(l) * heads.y_bins;
      for (int b = 0; b < heads.x_bins; ++b) x[b] += heads.x_bias[static_cast<size_t>(b)];
      for (int b = 0; b < heads.y_bins; ++b) y[b] += heads.y_bias[static_cast<size_t>(b)];
      for (size_t f = 0; f < features; ++f) {
        const float s = spikes[f * static_cast<size_t>(L) + static_cast<size_t>(l)];
        if (s == 0) continue;
        ++head_activity.input_active;
        const float* wx = head_x_.data() + f * static_cast<size_t>(heads.x_bins);
        const float* wy = head_y_.data() + f * static_cast<size_t>(heads.y_bins);
        for (int b = 0; b < heads.x_bins; ++b) x[b] += s * wx[b];
        for (int b = 0; b < heads.y_bins; ++b) y[b] += s * wy[b];
        head_activity.synaptic_ops += heads.x_bins + heads.y_bins;
      }
    }
    head_activity.input_size += static_cast<int64_t>(spikes.size());
  }

  for (const Layer& layer : layers_) {
    output.layers.push_back(layer.activity);
    output.work.synaptic_ops += layer.activity.synaptic_ops;
    output.work.spikes += layer.activity.spikes;
    output.work.neuron_updates_active += layer.activity.neurons * steps;
  }
  output.layers.push_back(head_activity);
  output.work.synaptic_ops += head_activity.synaptic_ops;
  output.work.neuron_updates_active += head_activity.neurons * steps;
  output.work.time_steps = steps;
  output.landmarks = spose::DecodeSimcc(output.x_logits, output.y_logits, heads.landmarks,
                                        {heads.split_ratio, pool});
  return output;
}

}  // namespace neuropose::backends::cpu
