// The `cpu` executor of SPose (spose/network.h): float32, frame by frame, every convolution
// event-driven (ConvMode::kEventDriven: each non-zero input adds its weights to the outputs it
// reaches, so the work is proportional to the spikes) or, for comparison, dense
// (ConvMode::kDenseIm2col: im2col and one Eigen GEMM per layer and frame, the same arithmetic
// whatever the spikes). Both give the same spikes up to float rounding at the threshold.
// A ReLU network (spose::Neuron::kRelu) runs once on the stack's frames summed, its activations
// real-valued: the event-driven mode then skips only the zero activations.
#pragma once

#include <string_view>
#include <vector>

#include "spose/event_driven_conv.h"
#include "spose/executor.h"
#include "spose/network.h"

namespace neuropose::backends::cpu {

enum class ConvMode { kEventDriven, kDenseIm2col };

class SPoseCpuExecutor final : public spose::SPoseExecutor {
 public:
  // `network` must be valid (spose::ValidateNetwork) and outlive the executor.
  explicit SPoseCpuExecutor(const spose::SPoseNetwork& network,
                            ConvMode mode = ConvMode::kEventDriven);

  std::string_view name() const override { return "cpu"; }
  absl::StatusOr<spose::SPoseOutput> Run(const events::EventStack& stack) override;

 private:
  // A convolution with its weights in both layouts, its output shape and its IAF state.
  struct Layer {
    const spose::ConvLayer* conv = nullptr;
    int in_h = 0, in_w = 0, out_h = 0, out_w = 0;
    std::vector<float> scatter_weights;  // [in][ky][kx][out]: one input's fan-out contiguous
    std::vector<float> potential;        // IAF membrane, [y][x][c] (unused by ReLU)
    std::vector<float> spikes;           // this frame's output spikes (ReLU: activations)
    spose::LayerActivity activity;
  };

  int AddLayer(const spose::ConvLayer& conv, int in_h, int in_w);
  // Runs `layer` on `input` ([in_h][in_w][in]) for one frame: synaptic input, then IAF
  // (or ReLU).
  void Step(Layer& layer, const std::vector<float>& input);
  void Accumulate(Layer& layer, const std::vector<float>& input, std::vector<float>& current);
  // The stem's spikes max-pooled (an OR over 3x3, stride 2) into pooled_.
  void MaxPool(const Layer& stem);

  const spose::SPoseNetwork& network_;
  ConvMode mode_;
  std::vector<Layer> layers_;             // stem, the blocks' convolutions, final
  spose::Wiring<float> wiring_;           // stem, blocks and final as indices into layers_
  std::vector<float> head_x_, head_y_;    // [features][bins]: one spike's fan-out contiguous
  std::vector<float> input_;              // the pooled frame, [y][x][2]
  std::vector<float> frame_;              // ReLU: one pooled frame, summed into input_
  std::vector<float> pooled_;             // the stem's max-pooled spikes
  std::vector<float> current_, columns_;  // scratch
};

}  // namespace neuropose::backends::cpu
