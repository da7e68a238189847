// SPose as a libtorch module, built from (and exported back to) the spose::SPoseNetwork
// description, with the same semantics as the executors: IAF neurons (single spike, reset by
// subtraction) whose spike has a sigmoid surrogate gradient (SpikingJelly's Sigmoid, alpha 4),
// SEW ADD/IAND, the stem's OR max pooling, heads integrating over the frames; and 8-bit
// quantization-aware training (spose/weight_quantization.h's rule; biases on the layer's grid).
// With quantized weights and integer input counts every sum is exact in float32, so the
// exported network gives the executors' outputs bit for bit. The ReLU variant (spose::Neuron::
// kRelu) runs once on the frames summed, in float (no quantization: it stands for a
// conventional network on a GPU or CPU), and matches the cpu executor to float rounding.
#pragma once

#include <vector>

#include <torch/torch.h>

#include "spose/network.h"

namespace neuropose::training {

class SPoseModuleImpl : public torch::nn::Module {
 public:
  // The architecture (and its weights, as the initial values when `keep_weights`).
  SPoseModuleImpl(const spose::SPoseNetwork& architecture, bool keep_weights);

  // inputs: [B][J][2][H][W] pooled counts. Returns the last frame's x logits [B][L][x_bins]
  // and y logits [B][L][y_bins].
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& inputs);

  // The quantized weights written into a copy of the architecture.
  spose::SPoseNetwork Export() const;

 private:
  struct Conv {
    const spose::ConvLayer* layer;
    torch::nn::Conv2d conv{nullptr};
  };
  torch::Tensor RunConv(const Conv& conv, const torch::Tensor& input) const;
  std::pair<torch::Tensor, torch::Tensor> ForwardRelu(const torch::Tensor& inputs);
  // The weights as run: 8-bit fake-quantized for spiking networks, as they are for ReLU.
  torch::Tensor Weights(const torch::Tensor& w) const;
  torch::Tensor Bias(const torch::Tensor& b, const torch::Tensor& w) const;

  spose::SPoseNetwork architecture_;
  Conv stem_;
  std::vector<std::vector<Conv>> blocks_;
  std::vector<Conv> downsamples_;  // one per block; conv null without one
  Conv final_;
  torch::nn::Linear head_x_{nullptr}, head_y_{nullptr};
};
TORCH_MODULE(SPoseModule);

// Fake quantization with a straight-through gradient: the weights' values after
// spose::QuantizeInPlace, the gradient of the identity.
torch::Tensor FakeQuantize(const torch::Tensor& weights);
// Biases on the grid of the layer's weight scale (mantissas clipped to 16 bits).
torch::Tensor FakeQuantizeBias(const torch::Tensor& bias, const torch::Tensor& weights);

}  // namespace neuropose::training
