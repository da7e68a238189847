// SPose on the loihi2 executor: bit-exact to the float cpu executor on weights on the 8-bit
// grid, saturation reported when the datapath overflows, and the chip mapping's report.
#include <gtest/gtest.h>

#include "absl/strings/str_join.h"
#include "backends/cpu/spose_cpu_executor.h"
#include "backends/loihi2/spose_chip_mapping.h"
#include "backends/loihi2/spose_loihi2_executor.h"
#include "tests/spose_networks.h"

namespace neuropose::spose {
namespace {

using backends::cpu::SPoseCpuExecutor;
using backends::loihi2::DefaultLoihi2Profile;
using backends::loihi2::MapSPose;
using backends::loihi2::SPoseChipReport;
using backends::loihi2::SPoseLoihi2Executor;

TEST(SPoseLoihi2, IntegerDatapathEqualsTheFloatExecutorOnGridWeights) {
  for (const Connect connect : {Connect::kAdd, Connect::kIand}) {
    for (const bool max_pool : {false, true}) {
      for (uint32_t seed = 1; seed <= 3; ++seed) {
        const SPoseNetwork net = RandomNetwork(seed, connect, max_pool);
        Stack stack = RandomStack(seed + 50, 24, 31);
        SPoseCpuExecutor cpu(net);
        absl::StatusOr<std::unique_ptr<SPoseLoihi2Executor>> loihi =
            SPoseLoihi2Executor::Create(net);
        ASSERT_TRUE(loihi.ok()) << loihi.status();
        EXPECT_EQ((*loihi)->requantized(), 0);
        absl::StatusOr<SPoseOutput> a = cpu.Run(stack.view);
        absl::StatusOr<SPoseOutput> b = (*loihi)->Run(stack.view);
        ASSERT_TRUE(a.ok() && b.ok());
        EXPECT_EQ(a->x_logits, b->x_logits);
        EXPECT_EQ(a->y_logits, b->y_logits);
        ASSERT_EQ(a->layers.size(), b->layers.size());
        int64_t spikes = 0;
        for (size_t i = 0; i < a->layers.size(); ++i) {
          EXPECT_EQ(a->layers[i].spikes, b->layers[i].spikes) << a->layers[i].name;
          EXPECT_EQ(a->layers[i].synaptic_ops, b->layers[i].synaptic_ops) << a->layers[i].name;
          spikes += a->layers[i].spikes;
        }
        EXPECT_GT(spikes, 0);
        ASSERT_TRUE(b->chip.has_value());
        EXPECT_EQ(b->chip->saturations, 0);
        EXPECT_EQ(b->chip->wraps, 0);
        const SPoseChipReport& report = (*loihi)->chip_report();
        EXPECT_EQ(b->work.time_steps, 5 + report.depth - 1);
        EXPECT_EQ(b->chip->source, "modeled");
        EXPECT_GT(b->chip->chip_time_s, 0);
        EXPECT_GT(b->chip->dynamic_energy_j, 0);
      }
    }
  }
}

TEST(SPoseLoihi2, OverflowIsCountedAndChangesTheResult) {
  // 30,000 events per pixel and frame (120,000 per pooled input) into positive stem weights of
  // 0.5 (mantissa 64 on a 2^-7 grid): the synaptic input, ~10^9 state units, wraps the 24-bit
  // accumulator, so neurons the float executor fires stay silent or fire at random; a huge
  // bias saturates the 24-bit state.
  SPoseNetwork net = RandomNetwork(4, Connect::kAdd);
  std::fill(net.stem.weights.begin(), net.stem.weights.end(), 0.5f);
  net.blocks[0].main[0].bias[0] = 1 << 20;
  Stack stack(5, 24, 31);
  std::fill(stack.data.begin(), stack.data.end(), 30000.f);
  absl::StatusOr<std::unique_ptr<SPoseLoihi2Executor>> loihi = SPoseLoihi2Executor::Create(net);
  ASSERT_TRUE(loihi.ok()) << loihi.status();
  absl::StatusOr<SPoseOutput> out = (*loihi)->Run(stack.view);
  ASSERT_TRUE(out.ok());
  EXPECT_GT(out->chip->wraps, 0);
  EXPECT_GT(out->chip->saturations, 0);
  SPoseCpuExecutor cpu(net);
  absl::StatusOr<SPoseOutput> reference = cpu.Run(stack.view);
  ASSERT_TRUE(reference.ok());
  EXPECT_EQ(reference->layers[0].spikes, reference->layers[0].neurons * 5);
  EXPECT_LT(out->layers[0].spikes, reference->layers[0].spikes);
}

TEST(SPoseLoihi2, OffGridWeightsAreRoundedAndCounted) {
  SPoseNetwork net = RandomNetwork(2, Connect::kAdd);
  net.blocks[0].main[0].weights[0] += 1.f / 1024;  // not a multiple of 2^-7
  absl::StatusOr<std::unique_ptr<SPoseLoihi2Executor>> loihi = SPoseLoihi2Executor::Create(net);
  ASSERT_TRUE(loihi.ok());
  EXPECT_EQ((*loihi)->requantized(), 1);
}

TEST(SPoseLoihi2, RefusesWhatTheIntegerDatapathCannotRepresent) {
  SPoseNetwork net = RandomNetwork(2, Connect::kAdd);
  net.threshold = 0.7f;
  absl::StatusOr<std::unique_ptr<SPoseLoihi2Executor>> loihi = SPoseLoihi2Executor::Create(net);
  ASSERT_FALSE(loihi.ok());
  EXPECT_EQ(loihi.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(loihi.status().message().find("power-of-two"), std::string::npos);
  net.threshold = 1;
  loihi = SPoseLoihi2Executor::Create(net);
  ASSERT_TRUE(loihi.ok());
  Stack wrong(4, 24, 31);
  EXPECT_EQ((*loihi)->Run(wrong.view).status().code(), absl::StatusCode::kInvalidArgument);
  // The ReLU comparison network is not spiking: cpu only.
  net.neuron = Neuron::kRelu;
  loihi = SPoseLoihi2Executor::Create(net);
  EXPECT_EQ(loihi.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(loihi.status().message().find("ReLU"), std::string::npos) << loihi.status();
}

TEST(SPoseChipMapping, SmallNetworkPlacesEveryPopulation) {
  const SPoseNetwork net = RandomNetwork(1, Connect::kAdd, /*max_pool=*/true);
  absl::StatusOr<SPoseChipReport> report = MapSPose(net, DefaultLoihi2Profile());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->fits_one_chip()) << absl::StrJoin(report->limits_broken, "; ");
  EXPECT_EQ(report->chips, 1);
  // stem, max pool, 2 blocks of (2 convs + connect), final, heads.
  EXPECT_EQ(report->depth, 1 + 1 + 3 + 3 + 1 + 1);
  int64_t neurons = 0, synapses = 0;
  int cores = 0;
  for (const auto& p : report->populations) {
    neurons += p.neurons;
    synapses += p.synapses;
    cores += p.cores;
    EXPECT_EQ(p.synapses, p.neurons * p.fan_in) << p.name;
  }
  EXPECT_EQ(report->neurons, neurons);
  EXPECT_EQ(report->synapses, synapses);
  EXPECT_EQ(report->cores, cores);
  EXPECT_EQ(static_cast<int>(report->mapping.per_core.size()), cores);
  const NetworkSize size = SizeOf(net);
  EXPECT_EQ(report->neurons, size.spiking_neurons + size.head_neurons +
                                 /*max pool*/ 6 * 8 * 8 + /*connects*/ 6 * 8 * 8 + 3 * 4 * 12);
}

TEST(SPoseChipMapping, ThePapersNetworkDoesNotFitOneChipAndSaysByHowMuch) {
  const SPoseNetwork net =
      SewResNet50SPose({.input_height = 256, .input_width = 192, .landmarks = 17});
  absl::StatusOr<SPoseChipReport> report = MapSPose(net, DefaultLoihi2Profile());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_FALSE(report->fits_one_chip());
  EXPECT_GT(report->neurons, 10'000'000);
  EXPECT_GT(report->chips, 10);
  const std::string limits = absl::StrJoin(report->limits_broken, "; ");
  EXPECT_NE(limits.find("neurons, a chip has 1000000"), std::string::npos) << limits;
  EXPECT_NE(limits.find("cores, a chip has 120"), std::string::npos) << limits;
  EXPECT_NE(limits.find("fan-in of stage4"), std::string::npos) << limits;
}

}  // namespace
}  // namespace neuropose::spose
