#include "training/spose_module.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "spose/weight_quantization.h"

namespace neuropose::training {
namespace {

constexpr double kSurrogateAlpha = 4.0;  // SpikingJelly surrogate.Sigmoid's default
constexpr int kBiasBits = 16;

// Heaviside forward, alpha·σ'(alpha·x) backward.
struct SpikeFunction : public torch::autograd::Function<SpikeFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor x) {
    ctx->save_for_backward({x});
    return (x >= 0).to(x.dtype());
  }
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grad) {
    const torch::Tensor x = ctx->get_saved_variables()[0];
    const torch::Tensor s = torch::sigmoid(kSurrogateAlpha * x);
    return {grad[0] * kSurrogateAlpha * s * (1 - s)};
  }
};

// v += input; s = [v >= θ]; v -= θ s.
torch::Tensor Fire(torch::Tensor& v, const torch::Tensor& input, double threshold) {
  v = v.defined() ? v + input : input;
  const torch::Tensor s = SpikeFunction::apply(v - threshold);
  v = v - threshold * s;
  return s;
}

double Scale(const torch::Tensor& weights) {
  const double max_abs = weights.detach().abs().max().item<double>();
  return std::ldexp(1.0, spose::WeightExponent(max_abs));
}

torch::Tensor ToTorchLayout(const spose::ConvLayer& c) {
  // [out][ky][kx][in] -> [out][in][ky][kx]
  return torch::from_blob(const_cast<float*>(c.weights.data()),
                          {c.out_channels, c.kernel, c.kernel, c.in_channels}, torch::kFloat32)
      .permute({0, 3, 1, 2})
      .contiguous()
      .clone();
}

}  // namespace

torch::Tensor FakeQuantize(const torch::Tensor& weights) {
  const double scale = Scale(weights);
  const double lo = -std::ldexp(1.0, spose::kWeightBits - 1);
  const double hi = std::ldexp(1.0, spose::kWeightBits - 1) - 1;
  const torch::Tensor q = torch::clamp(torch::round(weights.detach() / scale), lo, hi) * scale;
  return weights + (q - weights).detach();
}

torch::Tensor FakeQuantizeBias(const torch::Tensor& bias, const torch::Tensor& weights) {
  const double scale = Scale(weights);
  const double limit = std::ldexp(1.0, kBiasBits - 1) - 1;
  const torch::Tensor q = torch::clamp(torch::round(bias.detach() / scale), -limit, limit) * scale;
  return bias + (q - bias).detach();
}

SPoseModuleImpl::SPoseModuleImpl(const spose::SPoseNetwork& architecture, bool keep_weights)
    : architecture_(architecture) {
  const auto make = [&](const spose::ConvLayer& c) {
    Conv conv{&c,
              torch::nn::Conv2d(torch::nn::Conv2dOptions(c.in_channels, c.out_channels, c.kernel)
                                    .stride(c.stride)
                                    .padding(c.padding)
                                    .bias(true))};
    std::string name = c.name;  // torch names may not hold dots
    std::replace(name.begin(), name.end(), '.', '_');
    register_module(name, conv.conv);
    if (keep_weights) {
      torch::NoGradGuard no_grad;
      conv.conv->weight.copy_(ToTorchLayout(c));
      conv.conv->bias.copy_(torch::tensor(c.bias));
    }
    return conv;
  };
  // Pointers into architecture_ (the copy this module owns).
  stem_ = make(architecture_.stem);
  for (const spose::SewBlock& b : architecture_.blocks) {
    std::vector<Conv> main;
    for (const spose::ConvLayer& c : b.main) main.push_back(make(c));
    blocks_.push_back(std::move(main));
    downsamples_.push_back(b.has_downsample ? make(b.downsample) : Conv{nullptr});
  }
  final_ = make(architecture_.final_conv);
  const spose::SimccHeads& h = architecture_.heads;
  const int features = architecture_.feature_height() * architecture_.feature_width();
  head_x_ = register_module("heads_x", torch::nn::Linear(features, h.x_bins));
  head_y_ = register_module("heads_y", torch::nn::Linear(features, h.y_bins));
  if (keep_weights) {
    torch::NoGradGuard no_grad;
    head_x_->weight.copy_(torch::tensor(h.x_weights).view({h.x_bins, features}));
    head_x_->bias.copy_(torch::tensor(h.x_bias));
    head_y_->weight.copy_(torch::tensor(h.y_weights).view({h.y_bins, features}));
    head_y_->bias.copy_(torch::tensor(h.y_bias));
  }
}

torch::Tensor SPoseModuleImpl::Weights(const torch::Tensor& w) const {
  return architecture_.neuron == spose::Neuron::kRelu ? w : FakeQuantize(w);
}

torch::Tensor SPoseModuleImpl::Bias(const torch::Tensor& b, const torch::Tensor& w) const {
  return architecture_.neuron == spose::Neuron::kRelu ? b : FakeQuantizeBias(b, w);
}

torch::Tensor SPoseModuleImpl::RunConv(const Conv& conv, const torch::Tensor& input) const {
  const torch::Tensor& w = conv.conv->weight;
  return torch::conv2d(input, Weights(w), Bias(conv.conv->bias, w), conv.layer->stride,
                       conv.layer->padding);
}

std::pair<torch::Tensor, torch::Tensor> SPoseModuleImpl::ForwardRelu(const torch::Tensor& inputs) {
  torch::Tensor s = torch::relu(RunConv(stem_, inputs.sum(1)));
  if (architecture_.stem_max_pool) s = torch::max_pool2d(s, 3, 2, 1);
  for (size_t b = 0; b < blocks_.size(); ++b) {
    torch::Tensor main = s;
    for (const Conv& conv : blocks_[b]) main = torch::relu(RunConv(conv, main));
    const torch::Tensor shortcut =
        downsamples_[b].layer != nullptr ? torch::relu(RunConv(downsamples_[b], s)) : s;
    s = main + shortcut;
  }
  s = torch::relu(RunConv(final_, s));
  const torch::Tensor flat = s.reshape({inputs.size(0), architecture_.heads.landmarks, -1});
  return {head_x_->forward(flat), head_y_->forward(flat)};
}

std::pair<torch::Tensor, torch::Tensor> SPoseModuleImpl::forward(const torch::Tensor& inputs) {
  if (architecture_.neuron == spose::Neuron::kRelu) return ForwardRelu(inputs);
  const double theta = architecture_.threshold;
  const int64_t B = inputs.size(0), J = inputs.size(1);
  const int L = architecture_.heads.landmarks;
  // Membrane potentials, one per convolution, reset for every batch of stacks.
  torch::Tensor v_stem, v_final;
  std::vector<std::vector<torch::Tensor>> v_main(blocks_.size());
  std::vector<torch::Tensor> v_down(blocks_.size());
  for (size_t b = 0; b < blocks_.size(); ++b) v_main[b].resize(blocks_[b].size());
  torch::Tensor x_logits, y_logits;
  const torch::Tensor wx = FakeQuantize(head_x_->weight), wy = FakeQuantize(head_y_->weight);
  const torch::Tensor bx = FakeQuantizeBias(head_x_->bias, head_x_->weight);
  const torch::Tensor by = FakeQuantizeBias(head_y_->bias, head_y_->weight);
  for (int64_t j = 0; j < J; ++j) {
    torch::Tensor s = Fire(v_stem, RunConv(stem_, inputs.select(1, j)), theta);
    if (architecture_.stem_max_pool) s = torch::max_pool2d(s, 3, 2, 1);
    for (size_t b = 0; b < blocks_.size(); ++b) {
      torch::Tensor main = s;
      for (size_t c = 0; c < blocks_[b].size(); ++c) {
        main = Fire(v_main[b][c], RunConv(blocks_[b][c], main), theta);
      }
      const torch::Tensor shortcut = downsamples_[b].layer != nullptr
                                         ? Fire(v_down[b], RunConv(downsamples_[b], s), theta)
                                         : s;
      s = architecture_.blocks[b].connect == spose::Connect::kAdd ? main + shortcut
                                                                  : (1 - main) * shortcut;
    }
    s = Fire(v_final, RunConv(final_, s), theta);
    const torch::Tensor flat = s.reshape({B, L, -1});
    const torch::Tensor fx = torch::nn::functional::linear(flat, wx, bx);
    const torch::Tensor fy = torch::nn::functional::linear(flat, wy, by);
    x_logits = x_logits.defined() ? x_logits + fx : fx;
    y_logits = y_logits.defined() ? y_logits + fy : fy;
  }
  return {x_logits, y_logits};
}

spose::SPoseNetwork SPoseModuleImpl::Export() const {
  torch::NoGradGuard no_grad;
  spose::SPoseNetwork out = architecture_;
  const auto copy = [](const torch::Tensor& t, std::vector<float>& to) {
    const torch::Tensor c = t.detach().contiguous().to(torch::kFloat32);
    to.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  };
  const auto conv = [&](const Conv& from, spose::ConvLayer& to) {
    const torch::Tensor& w = from.conv->weight;
    copy(Weights(w).permute({0, 2, 3, 1}), to.weights);  // back to [out][ky][kx][in]
    copy(Bias(from.conv->bias, w), to.bias);
  };
  conv(stem_, out.stem);
  for (size_t b = 0; b < blocks_.size(); ++b) {
    for (size_t c = 0; c < blocks_[b].size(); ++c) conv(blocks_[b][c], out.blocks[b].main[c]);
    if (downsamples_[b].layer != nullptr) conv(downsamples_[b], out.blocks[b].downsample);
  }
  conv(final_, out.final_conv);
  copy(Weights(head_x_->weight), out.heads.x_weights);
  copy(Bias(head_x_->bias, head_x_->weight), out.heads.x_bias);
  copy(Weights(head_y_->weight), out.heads.y_weights);
  copy(Bias(head_y_->bias, head_y_->weight), out.heads.y_bias);
  return out;
}

}  // namespace neuropose::training
