// SPose, the spiking landmark regressor (the source paper's Sec. "SNN for landmark
// regression"), described once as data; executors (backends/cpu, backends/loihi2) run it.
//
// The network: a SEW-ResNet backbone of spiking convolutions, a final 1x1 spiking convolution
// to one channel per landmark, and SimCC heads (shared across landmarks) classifying each
// landmark's x over x_bins and y over y_bins. It is stepped once per frame of an event stack
// (J frames); neuron state persists across the frames of one stack and starts at zero for each.
//
// Neuron (every "spiking" layer): Integrate-and-Fire, no leak, threshold θ, at most one spike per
// step, reset by subtraction: v += input; if v >= θ { spike = 1; v -= θ }. (Single spike and soft
// reset: binary spikes keep convolutions event-driven; the residual charge keeps information that
// a hard reset would drop.)
// SEW blocks (Fang et al., NeurIPS 2021): out = g(main(s), shortcut(s)), main a chain of spiking
// convolutions, shortcut the block's input spikes or a spiking 1x1 downsample convolution when
// the shape changes; g = ADD (a + b: payloads 0, 1, 2, graded spikes on Loihi 2) or IAND
// ((1 - a) AND b, binary). Convolutions have biases; there is no batch normalization (the
// trainer uses none, so nothing is folded into them).
// Heads: integrators, not spiking: the x (y) logits after frame j are the sum over frames 1..j
// of W_x s_j + b_x, s_j the landmark channel's flattened h·w spikes, and the prediction is the
// logits after the last frame, i.e. summed over all J frames. The paper reads the last frame's
// output alone: a deviation, listed with the others in the README ("SPose and the paper").
// Input: each stack frame's [2][H][W] counts (OFF, ON) sum-pooled by input_pool x input_pool
// and multiplied by input_scale. Layout of every tensor here: channels-last [y][x][c].
//
// The ReLU variant (neuron = kRelu) is the same backbone as a plain, non-spiking network, the
// paper's frame-based comparison: every IAF becomes a ReLU, SEW ADD a residual sum (IAND has no
// ReLU meaning and is refused), the stem's max pooling a max over real values, and the network
// runs once on the stack's J frames summed (an event-count image) instead of stepping them; the
// heads read the final ReLU's activations. It runs on the cpu executor only.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace neuropose::spose {

struct ConvLayer {
  std::string name;
  int in_channels = 0;
  int out_channels = 0;
  int kernel = 3;
  int stride = 1;
  int padding = 1;
  // [out][ky][kx][in] (the kernel of output channel o is contiguous), then out biases.
  std::vector<float> weights;
  std::vector<float> bias;

  size_t weight_count() const {
    return static_cast<size_t>(out_channels) * kernel * kernel * in_channels;
  }
  int OutputSize(int input) const { return (input + 2 * padding - kernel) / stride + 1; }
};

enum class Connect { kAdd, kIand };
enum class Neuron { kIntegrateAndFire, kRelu };

struct SewBlock {
  std::string name;
  std::vector<ConvLayer> main;  // each followed by an IAF layer
  bool has_downsample = false;
  ConvLayer downsample;  // 1x1, followed by an IAF layer; used when has_downsample
  Connect connect = Connect::kAdd;
};

struct SimccHeads {
  int landmarks = 0;  // the final convolution's output channels
  int x_bins = 0;     // k·W_input: bins along x
  int y_bins = 0;
  double split_ratio = 2.0;  // k: bins per input pixel
  // [x_bins][h·w] and [y_bins][h·w] (h, w: the final feature map), then biases.
  std::vector<float> x_weights, x_bias, y_weights, y_bias;
};

struct SPoseNetwork {
  int input_height = 0;  // after pooling
  int input_width = 0;
  int input_pool = 1;  // sensor pixels per input pixel along each axis
  float input_scale = 1.0f;
  int frames = 5;          // J
  float threshold = 1.0f;  // θ of every IAF neuron
  Neuron neuron = Neuron::kIntegrateAndFire;

  ConvLayer stem;  // 2 input channels, followed by an IAF layer
  // SEW-ResNet's 3x3, stride 2, padding 1 max pooling after the stem: on spikes, an OR.
  bool stem_max_pool = false;
  static int MaxPoolSize(int input) { return (input - 1) / 2 + 1; }
  std::vector<SewBlock> blocks;
  ConvLayer final_conv;  // to `heads.landmarks` channels, followed by an IAF layer
  SimccHeads heads;

  // Feature map size after the final convolution.
  int feature_height() const { return FeatureSize(input_height); }
  int feature_width() const { return FeatureSize(input_width); }
  int FeatureSize(int input) const;
};

// OK when every layer's shapes chain and every weight array has its size; INVALID_ARGUMENT
// naming the first layer that does not.
absl::Status ValidateNetwork(const SPoseNetwork& network);

// Every convolution with its output shape, in execution order: the stem, each block's main
// convolutions then its downsample, the final convolution. Empty for an invalid network.
struct ConvShape {
  const ConvLayer* conv = nullptr;
  int height = 0, width = 0, channels = 0;
};
std::vector<ConvShape> ConvShapes(const SPoseNetwork& network);

// SPose as populations of neurons in execution order: each convolution, the stem's max pooling,
// each block's connection g(main, shortcut) (neurons of fan-in 2: ADD sums, IAND gates), and the
// heads (integrators). The chip mapper places these; the executors step the same structure
// through spose/event_driven_conv.h's wiring. Empty for an invalid network.
struct Population {
  std::string name;
  int64_t neurons = 0;
  int fan_in = 0;  // synapses per neuron
  // A population whose spikes it takes, and how many of this population's neurons one such
  // spike reaches (contiguous in this population's order).
  struct Input {
    int from = 0;
    double reach = 0;
  };
  std::vector<Input> inputs;
};
struct PopulationGraph {
  std::vector<Population> populations;
  int depth = 0;  // synaptic hops from the input to the heads
};
PopulationGraph Populations(const SPoseNetwork& network);

// Spiking neurons (every IAF of the network) and synapses (weights), for chip mapping.
struct NetworkSize {
  int64_t spiking_neurons = 0;
  int64_t head_neurons = 0;  // integrators, x and y bins of every landmark
  int64_t parameters = 0;    // weights and biases (shared kernels counted once)
  // Synaptic connections with kernels expanded (what a chip without weight sharing stores):
  // per output neuron, in_channels · kernel² (clipped at borders not subtracted).
  int64_t connections = 0;
  int64_t weight_layers = 0;  // convolutions and the two heads
};
NetworkSize SizeOf(const SPoseNetwork& network);

}  // namespace neuropose::spose
