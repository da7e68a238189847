// The `loihi2` executor of SPose: the network of spose/network.h on Loihi 2's integer datapath,
// with its chip mapping (spose_chip_mapping.h) and modeled time and energy per stack.
//
// Per convolution (and per head), one shared power-of-two exponent e = ceil(log2 max|w|) - 7
// and 8-bit mantissas (spose/weight_quantization.h, the rule the trainer's QAT applies; weights
// off that grid are rounded onto it and counted). The IAF state is an integer in units of
// 2^u, u = min(e, log2 θ), so weights enter as mantissa << (e - u) (Lava Dense's weight
// exponent), biases as integers and θ as 2^(log2 θ - u); θ and the input scale must be powers of
// two. Each step a neuron's synaptic input is summed in the dendritic accumulator (wraps at
// datapath.accumulator_bits), then v saturates at ±(2^(state_bits-1) - 1); spikes are binary
// (graded payloads 0..2 after an ADD, counts at the input). Heads integrate likewise in units of
// their own 2^e. For a QAT-trained model nothing wraps or saturates and every sum is exact, so
// the outputs equal the float `cpu` executor's bit for bit (tested).
// Time: populations chained with one-step delays pipeline the J frames: J + depth - 1 steps.
// Neuron updates: every population's neurons for its J steps with data (active) and the
// pipeline's other depth - 1 steps (inactive).
#pragma once

#include <memory>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/loihi2/hardware_profile.h"
#include "backends/loihi2/spose_chip_mapping.h"
#include "spose/event_driven_conv.h"
#include "spose/executor.h"
#include "spose/network.h"

namespace neuropose::backends::loihi2 {

class SPoseLoihi2Executor final : public spose::SPoseExecutor {
 public:
  // `network` must outlive the executor. INVALID_ARGUMENT for an invalid network, or a
  // threshold or input scale that is not a power of two.
  static absl::StatusOr<std::unique_ptr<SPoseLoihi2Executor>> Create(
      const spose::SPoseNetwork& network, const HardwareProfile& profile = DefaultLoihi2Profile());

  std::string_view name() const override { return "loihi2"; }
  absl::StatusOr<spose::SPoseOutput> Run(const events::EventStack& stack) override;

  const SPoseChipReport& chip_report() const { return report_; }
  // Weights and biases that were not on their layer's grid and were rounded onto it.
  int64_t requantized() const { return requantized_; }

 private:
  struct Layer {
    const spose::ConvLayer* conv = nullptr;
    int in_h = 0, in_w = 0, out_h = 0, out_w = 0;
    std::vector<int32_t> scatter;  // [in][ky][kx][out], mantissa << shift
    std::vector<int32_t> bias;     // in state units
    int32_t threshold = 0;
    std::vector<int32_t> v, spikes;  // [y][x][c]
    spose::LayerActivity activity;
  };
  struct Head {
    std::vector<int32_t> weights;  // [features][bins] mantissas
    std::vector<int32_t> bias;
    int exponent = 0;
  };

  SPoseLoihi2Executor(const spose::SPoseNetwork& network, const HardwareProfile& profile)
      : network_(network), profile_(profile) {}
  absl::Status Build();
  int AddLayer(const spose::ConvLayer& conv, int in_h, int in_w, int input_exponent);
  Head MakeHead(const std::vector<float>& weights, const std::vector<float>& bias, int bins,
                int features);
  void Step(Layer& layer, const std::vector<int32_t>& input);
  void StepHeads(const std::vector<int32_t>& spikes, std::vector<int64_t>& x_state,
                 std::vector<int64_t>& y_state, spose::LayerActivity& head_activity);
  spose::SPoseOutput ReadOut(const events::EventStack& stack, const std::vector<int64_t>& x_state,
                             const std::vector<int64_t>& y_state,
                             const spose::LayerActivity& head_activity,
                             int64_t relay_messages) const;
  // value / 2^exponent as an integer: rounded, and clipped to the 8-bit range when a
  // `mantissa`; a value that was not already on that grid is counted in requantized_.
  int32_t OnGrid(double value, int exponent, bool mantissa);

  const spose::SPoseNetwork& network_;
  const HardwareProfile& profile_;
  SPoseChipReport report_;
  int input_exponent_ = 0;  // log2 of the input scale
  int theta_exponent_ = 0;  // log2 θ
  std::vector<Layer> layers_;
  spose::Wiring<int32_t> wiring_;  // stem, blocks and final as indices into layers_
  Head head_x_, head_y_;
  std::vector<int32_t> input_, pooled_;
  std::vector<int64_t> current_;
  std::vector<float> frame_;
  int64_t requantized_ = 0;
  int64_t saturations_ = 0, wraps_ = 0;
};

}  // namespace neuropose::backends::loihi2
