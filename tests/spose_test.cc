// SPose as described in spose/network.h, run by the cpu executor: IAF semantics, SEW
// connections, the event-driven convolution against im2col and against a from-the-definition
// reference written here, SimCC coordinates, and validation.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "backends/cpu/spose_cpu_executor.h"
#include "events/event_stack.h"
#include "spose/architectures.h"
#include "spose/model_file.h"
#include "spose/network.h"
#include "spose/simcc.h"
#include "tests/spose_networks.h"
#include "tests/temp_path.h"

namespace neuropose::spose {
namespace {

using backends::cpu::ConvMode;
using backends::cpu::SPoseCpuExecutor;

// One 1x1 "pixel" network: stem 1x1 (weight w on both polarities), final 1x1 (weight 1).
SPoseNetwork OnePixel(float w) {
  SPoseNetwork net;
  net.input_height = net.input_width = 1;
  net.stem = Conv("stem", 2, 1, 1, 1, w);
  net.final_conv = Conv("final", 1, 1, 1, 1, 1.f);
  SetHeads(net, 1, 1.f);
  return net;
}

TEST(SPose, IntegrateAndFireFiresOncePerStepAndResetsBySubtraction) {
  // One ON count per frame into a weight 0.3: v = 0.3, 0.6, 0.9, 1.2 -> spike (0.2), 0.5.
  SPoseNetwork net = OnePixel(0.3f);
  ASSERT_TRUE(ValidateNetwork(net).ok()) << ValidateNetwork(net);
  SPoseCpuExecutor executor(net);
  Stack stack(5, 1, 1);
  for (int j = 0; j < 5; ++j) stack.at(j, 1, 0, 0) = 1;
  absl::StatusOr<SPoseOutput> out = executor.Run(stack.view);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->layers[0].spikes, 1);
  // A count of 5 in one frame is one spike, not five (v = 1.5 -> spike, 0.5 left; then 0.8,
  // 1.1 -> spike...).
  SPoseNetwork strong = OnePixel(1.5f);
  SPoseCpuExecutor strong_executor(strong);
  out = strong_executor.Run(stack.view);
  ASSERT_TRUE(out.ok());
  // v: 1.5 -> s, 0.5; 2.0 -> s, 1.0; 2.5 -> s, 1.5; 3.0 -> s, 2.0; 3.5 -> s: 5 spikes.
  EXPECT_EQ(out->layers[0].spikes, 5);
  // The heads integrate: each final spike adds 1 to every bin.
  EXPECT_FLOAT_EQ(out->x_logits[0], 5.f);
  // State starts at zero for every stack: the same stack gives the same output.
  absl::StatusOr<SPoseOutput> again = strong_executor.Run(stack.view);
  EXPECT_EQ(again->x_logits, out->x_logits);
}

TEST(SPose, SewConnectionsAddOrInhibit) {
  for (const Connect connect : {Connect::kAdd, Connect::kIand}) {
    SPoseNetwork net;
    net.input_height = net.input_width = 1;
    net.stem = Conv("stem", 2, 1, 1, 1, 1.f);  // fires on every frame with an event
    SewBlock block;
    block.name = "block";
    block.main.push_back(Conv("main", 1, 1, 1, 1, 1.f));  // fires with the stem
    block.connect = connect;
    net.blocks.push_back(block);
    // Final weight 0.5: ADD gives 2 (spike every frame), IAND gives 0 (main inhibits).
    net.final_conv = Conv("final", 1, 1, 1, 1, 0.5f);
    SetHeads(net, 1, 1.f);
    ASSERT_TRUE(ValidateNetwork(net).ok());
    SPoseCpuExecutor executor(net);
    Stack stack(5, 1, 1);
    for (int j = 0; j < 5; ++j) stack.at(j, 0, 0, 0) = 1;
    absl::StatusOr<SPoseOutput> out = executor.Run(stack.view);
    ASSERT_TRUE(out.ok());
    // layers: stem, main, final, heads; the heads' input is the final layer's spikes.
    EXPECT_EQ(out->layers.back().input_active, out->layers[2].spikes);
    EXPECT_EQ(out->layers[2].spikes, connect == Connect::kAdd ? 5 : 0);
  }
}

// SPose straight from spose/network.h's definition: gather convolutions, no tricks.
struct Reference {
  const SPoseNetwork& net;
  struct State {
    std::vector<float> v;
  };
  std::vector<float> Conv(const ConvLayer& c, const std::vector<float>& in, int h, int w, int& oh,
                          int& ow) {
    oh = c.OutputSize(h);
    ow = c.OutputSize(w);
    std::vector<float> out(static_cast<size_t>(oh) * ow * c.out_channels);
    for (int y = 0; y < oh; ++y) {
      for (int x = 0; x < ow; ++x) {
        for (int o = 0; o < c.out_channels; ++o) {
          float sum = c.bias[static_cast<size_t>(o)];
          for (int ky = 0; ky < c.kernel; ++ky) {
            for (int kx = 0; kx < c.kernel; ++kx) {
              const int iy = y * c.stride - c.padding + ky, ix = x * c.stride - c.padding + kx;
              if (iy < 0 || ix < 0 || iy >= h || ix >= w) continue;
              for (int i = 0; i < c.in_channels; ++i) {
                sum += c.weights[((static_cast<size_t>(o) * c.kernel + ky) * c.kernel + kx) *
                                     c.in_channels +
                                 i] *
                       in[(static_cast<size_t>(iy) * w + ix) * c.in_channels + i];
              }
            }
          }
          out[(static_cast<size_t>(y) * ow + x) * c.out_channels + o] = sum;
        }
      }
    }
    return out;
  }
  std::vector<float> Fire(std::vector<float>& v, const std::vector<float>& current) {
    if (net.neuron == Neuron::kRelu) {
      std::vector<float> a(current.size());
      for (size_t i = 0; i < a.size(); ++i) a[i] = std::max(current[i], 0.f);
      return a;
    }
    if (v.empty()) v.assign(current.size(), 0.f);
    std::vector<float> s(current.size());
    for (size_t i = 0; i < v.size(); ++i) {
      v[i] += current[i];
      s[i] = v[i] >= net.threshold ? 1.f : 0.f;
      v[i] -= s[i] * net.threshold;
    }
    return s;
  }
  std::pair<std::vector<float>, std::vector<float>> Run(Stack& stack) {
    std::map<const ConvLayer*, std::vector<float>> potentials;
    const SimccHeads& hd = net.heads;
    std::vector<float> xl(static_cast<size_t>(hd.landmarks) * hd.x_bins, 0.f);
    std::vector<float> yl(static_cast<size_t>(hd.landmarks) * hd.y_bins, 0.f);
    const int p = net.input_pool;
    // ReLU: one pass on the frames summed.
    const bool relu = net.neuron == Neuron::kRelu;
    for (int j = 0; j < (relu ? 1 : stack.view.frames); ++j) {
      int h = net.input_height, w = net.input_width, oh, ow;
      std::vector<float> in(static_cast<size_t>(h) * w * 2, 0.f);
      for (int f = relu ? 0 : j; f < (relu ? stack.view.frames : j + 1); ++f) {
        for (int c = 0; c < 2; ++c) {
          for (int y = 0; y < stack.view.height; ++y) {
            for (int x = 0; x < stack.view.width; ++x) {
              in[(static_cast<size_t>(y / p) * w + x / p) * 2 + c] += stack.at(f, c, y, x);
            }
          }
        }
      }
      std::vector<float> s = Fire(potentials[&net.stem], Conv(net.stem, in, h, w, oh, ow));
      h = oh;
      w = ow;
      if (net.stem_max_pool) {
        const int C = net.stem.out_channels, ph = (h - 1) / 2 + 1, pw = (w - 1) / 2 + 1;
        std::vector<float> pooled(static_cast<size_t>(ph) * pw * C, 0.f);
        for (int y = 0; y < ph; ++y) {
          for (int x = 0; x < pw; ++x) {
            for (int dy = -1; dy <= 1; ++dy) {
              for (int dx = -1; dx <= 1; ++dx) {
                const int sy = 2 * y + dy, sx = 2 * x + dx;
                if (sy < 0 || sx < 0 || sy >= h || sx >= w) continue;
                for (int c = 0; c < C; ++c) {
                  float& o = pooled[(static_cast<size_t>(y) * pw + x) * C + c];
                  o = std::max(o, s[(static_cast<size_t>(sy) * w + sx) * C + c]);
                }
              }
            }
          }
        }
        s = pooled;
        h = ph;
        w = pw;
      }
      for (const SewBlock& b : net.blocks) {
        std::vector<float> m = s;
        int mh = h, mw = w;
        for (const ConvLayer& c : b.main) {
          m = Fire(potentials[&c], Conv(c, m, mh, mw, oh, ow));
          mh = oh;
          mw = ow;
        }
        std::vector<float> sc = s;
        if (b.has_downsample)
          sc = Fire(potentials[&b.downsample], Conv(b.downsample, s, h, w, oh, ow));
        for (size_t i = 0; i < m.size(); ++i) {
          m[i] = b.connect == Connect::kAdd ? m[i] + sc[i] : (1 - m[i]) * sc[i];
        }
        s = m;
        h = mh;
        w = mw;
      }
      s = Fire(potentials[&net.final_conv], Conv(net.final_conv, s, h, w, oh, ow));
      const int F = oh * ow;
      // One head: logits[l][bin] += bias[bin] + sum_f weights[bin][f] s[f][l].
      const auto head = [&](int bins, const std::vector<float>& weights,
                            const std::vector<float>& bias, std::vector<float>& logits) {
        for (int l = 0; l < hd.landmarks; ++l) {
          for (int bin = 0; bin < bins; ++bin) {
            float sum = bias[static_cast<size_t>(bin)];
            for (int f = 0; f < F; ++f) {
              sum += weights[static_cast<size_t>(bin) * F + f] *
                     s[static_cast<size_t>(f) * hd.landmarks + l];
            }
            logits[static_cast<size_t>(l) * bins + bin] += sum;
          }
        }
      };
      head(hd.x_bins, hd.x_weights, hd.x_bias, xl);
      head(hd.y_bins, hd.y_weights, hd.y_bias, yl);
    }
    return {xl, yl};
  }
};

TEST(SPose, EventDrivenIm2colAndTheDefinitionAgreeExactly) {
  for (const Connect connect : {Connect::kAdd, Connect::kIand}) {
    for (uint32_t seed = 1; seed <= 4; ++seed) {
      const SPoseNetwork net = RandomNetwork(seed, connect, /*max_pool=*/seed == 4);
      ASSERT_TRUE(ValidateNetwork(net).ok()) << ValidateNetwork(net);
      Stack stack = RandomStack(seed + 100, 24, 31);  // 31 columns pool to 16 (the last half)
      SPoseCpuExecutor event_driven(net, ConvMode::kEventDriven);
      SPoseCpuExecutor dense(net, ConvMode::kDenseIm2col);
      absl::StatusOr<SPoseOutput> a = event_driven.Run(stack.view);
      absl::StatusOr<SPoseOutput> b = dense.Run(stack.view);
      ASSERT_TRUE(a.ok()) << a.status();
      ASSERT_TRUE(b.ok());
      const auto [x, y] = Reference{net}.Run(stack);
      EXPECT_EQ(a->x_logits, x);
      EXPECT_EQ(a->y_logits, y);
      EXPECT_EQ(b->x_logits, x);
      EXPECT_EQ(b->y_logits, y);
      int64_t spikes = 0;
      for (size_t i = 0; i < a->layers.size(); ++i) {
        EXPECT_EQ(a->layers[i].spikes, b->layers[i].spikes) << a->layers[i].name;
        EXPECT_EQ(a->layers[i].input_active, b->layers[i].input_active) << a->layers[i].name;
        // Event-driven work is bounded by the dense work and shrinks with the spikes.
        EXPECT_LE(a->layers[i].synaptic_ops, b->layers[i].synaptic_ops) << a->layers[i].name;
        spikes += a->layers[i].spikes;
      }
      EXPECT_GT(spikes, 0);
      EXPECT_LT(a->work.synaptic_ops, b->work.synaptic_ops);
      EXPECT_EQ(a->work.time_steps, 5);
    }
  }
}

// The non-spiking comparison: the same backbone with ReLUs, one pass on the summed frames.
TEST(SPose, ReluVariantRunsOnceOnTheSummedFramesAsDefined) {
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    SPoseNetwork net = RandomNetwork(seed, Connect::kAdd, /*max_pool=*/seed == 3);
    net.neuron = Neuron::kRelu;
    ASSERT_TRUE(ValidateNetwork(net).ok()) << ValidateNetwork(net);
    Stack stack = RandomStack(seed + 100, 24, 31);
    SPoseCpuExecutor event_driven(net, ConvMode::kEventDriven);
    SPoseCpuExecutor dense(net, ConvMode::kDenseIm2col);
    absl::StatusOr<SPoseOutput> a = event_driven.Run(stack.view);
    absl::StatusOr<SPoseOutput> b = dense.Run(stack.view);
    ASSERT_TRUE(a.ok()) << a.status();
    ASSERT_TRUE(b.ok()) << b.status();
    const auto [x, y] = Reference{net}.Run(stack);
    // Real-valued activations: the three sum in different orders.
    float scale = 1;
    for (const float v : x) scale = std::max(scale, std::abs(v));
    for (size_t i = 0; i < x.size(); ++i) {
      EXPECT_NEAR(a->x_logits[i], x[i], 1e-5 * scale) << i;
      EXPECT_NEAR(b->x_logits[i], x[i], 1e-5 * scale) << i;
    }
    for (size_t i = 0; i < y.size(); ++i) EXPECT_NEAR(a->y_logits[i], y[i], 1e-5 * scale) << i;
    // Not the spiking network's answer, and one step instead of J.
    SPoseNetwork spiking = net;
    spiking.neuron = Neuron::kIntegrateAndFire;
    EXPECT_NE(SPoseCpuExecutor(spiking).Run(stack.view)->x_logits, a->x_logits);
    EXPECT_EQ(a->work.time_steps, 1);
    EXPECT_EQ(a->work.spikes, 0);
  }
  SPoseNetwork iand = RandomNetwork(1, Connect::kIand);
  iand.neuron = Neuron::kRelu;
  EXPECT_EQ(ValidateNetwork(iand).code(), absl::StatusCode::kInvalidArgument);
}

TEST(SPose, EventDrivenWorkIsExactlyTheFanOutOfActiveInputs) {
  // One ON count at (2, 3) of a 3x3 stride-1 stem with 4 channels: 9 outputs x 4 channels.
  SPoseNetwork net;
  net.input_height = 6;
  net.input_width = 6;
  net.stem = Conv("stem", 2, 4, 3, 1, 0.25f);
  net.final_conv = Conv("final", 4, 1, 1, 1, 0.f);
  SetHeads(net, 1, 0.f);
  SPoseCpuExecutor executor(net);
  Stack stack(5, 6, 6);
  stack.at(0, 1, 2, 3) = 1;
  absl::StatusOr<SPoseOutput> out = executor.Run(stack.view);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out->layers[0].input_active, 1);
  EXPECT_EQ(out->layers[0].synaptic_ops, 9 * 4);
  // In a corner only 4 of the 9 outputs exist.
  stack.at(0, 1, 2, 3) = 0;
  stack.at(0, 0, 0, 0) = 1;
  out = executor.Run(stack.view);
  EXPECT_EQ(out->layers[0].synaptic_ops, 4 * 4);
}

TEST(SPose, SimccBinsMapToSensorPixels) {
  const SimccGeometry g{2.0, 4};
  for (const double u : {0.0, 1.5, 17.25, 345.0}) {
    EXPECT_NEAR(BinToSensor(SensorToBin(u, g), g), u, 4.0 / 2.0 / 2.0 + 1e-9) << u;
  }
  // Input pixel 0 covers sensor pixels 0..3, centred at 1.5: bin 0.
  EXPECT_EQ(SensorToBin(1.5, g), 0);
  EXPECT_DOUBLE_EQ(BinToSensor(0, g), 1.5);
  std::vector<float> x(2 * 10, 0.f), y(2 * 8, 0.f);
  x[3] = 40;       // landmark 0, bin 3
  x[10 + 7] = 40;  // landmark 1, bin 7
  y[5] = 40;
  y[8 + 1] = 40;
  const std::vector<DecodedLandmark> d = DecodeSimcc(x, y, 2, g);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_DOUBLE_EQ(d[0].point.x(), BinToSensor(3, g));
  EXPECT_DOUBLE_EQ(d[1].point.y(), BinToSensor(1, g));
  EXPECT_GT(d[0].confidence, 0.99);
}

TEST(SPose, ValidationNamesTheLayerAndRunChecksTheStack) {
  SPoseNetwork net = RandomNetwork(1, Connect::kAdd);
  net.blocks[1].has_downsample = false;
  absl::Status status = ValidateNetwork(net);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("block 'b'"), std::string::npos) << status;
  net = RandomNetwork(1, Connect::kAdd);
  net.blocks[0].main[1].weights.pop_back();
  status = ValidateNetwork(net);
  EXPECT_NE(status.message().find("'a2'"), std::string::npos) << status;
  net = RandomNetwork(1, Connect::kAdd);
  net.heads.x_bias.pop_back();
  EXPECT_NE(ValidateNetwork(net).message().find("heads"), std::string::npos);

  net = RandomNetwork(1, Connect::kAdd);
  SPoseCpuExecutor executor(net);
  Stack wrong(5, 10, 10);
  EXPECT_EQ(executor.Run(wrong.view).status().code(), absl::StatusCode::kInvalidArgument);
  Stack short_stack(3, 24, 32);
  EXPECT_FALSE(executor.Run(short_stack.view).ok());
}

TEST(SPose, SizeCountsNeuronsParametersAndConnections) {
  SPoseNetwork net = OnePixel(1.f);
  const NetworkSize size = SizeOf(net);
  EXPECT_EQ(size.spiking_neurons, 2);  // stem and final, one neuron each
  EXPECT_EQ(size.parameters, (2 + 1) + (1 + 1) + 2 * (2 + 2));
  EXPECT_EQ(size.weight_layers, 4);
}

TEST(SPose, ThePapersSewResNet50IsExpressible) {
  // SimCC's 256 x 192 input, 25 landmarks (the paper's largest landmark set).
  const SPoseNetwork paper =
      SewResNet50SPose({.input_height = 256, .input_width = 192, .landmarks = 25});
  ASSERT_TRUE(ValidateNetwork(paper).ok()) << ValidateNetwork(paper);
  const NetworkSize size = SizeOf(paper);
  // 1 stem, 48 convolutions in 16 bottleneck blocks, 4 downsamples, 1 final, 2 heads.
  EXPECT_EQ(size.weight_layers, 56);
  EXPECT_EQ(paper.blocks.size(), 16u);
  // About 11 M spiking neurons at this input (the paper: "up to about 12.6 M").
  EXPECT_GT(size.spiking_neurons, 10'000'000);
  EXPECT_LT(size.spiking_neurons, 13'000'000);
  EXPECT_EQ(paper.feature_height(), 8);
  EXPECT_EQ(paper.feature_width(), 6);
  RecordProperty("spiking_neurons", std::to_string(size.spiking_neurons));
  RecordProperty("parameters", std::to_string(size.parameters));
  std::printf(
      "SEW-ResNet-50 SPose at 256x192: %lld spiking neurons, %lld parameters, %lld "
      "connections\n",
      static_cast<long long>(size.spiking_neurons), static_cast<long long>(size.parameters),
      static_cast<long long>(size.connections));
}

TEST(SPose, PopulationsDescribeEveryNeuronAndWhereItsSpikesComeFrom) {
  SPoseNetwork net = SewResNet50SPose({.input_height = 64, .input_width = 48, .landmarks = 5});
  net.stem_max_pool = true;
  ASSERT_TRUE(ValidateNetwork(net).ok()) << ValidateNetwork(net);
  const PopulationGraph graph = Populations(net);
  const NetworkSize size = SizeOf(net);
  // One population per convolution, the max pooling, one connection per block, the heads.
  ASSERT_EQ(graph.populations.size(),
            static_cast<size_t>(size.weight_layers - 2) + 1 + net.blocks.size() + 1);
  int64_t conv_neurons = 0;
  for (size_t i = 0; i < graph.populations.size(); ++i) {
    const Population& p = graph.populations[i];
    EXPECT_GT(p.neurons, 0) << p.name;
    // Execution order: every input comes from an earlier population; only the stem has none.
    EXPECT_EQ(p.inputs.empty(), i == 0) << p.name;
    for (const Population::Input& input : p.inputs) {
      EXPECT_LT(input.from, static_cast<int>(i)) << p.name;
      EXPECT_GT(input.reach, 0) << p.name;
    }
    const bool conv = p.name != "stem.max_pool" && p.name != "heads" && !p.name.ends_with(".add") &&
                      !p.name.ends_with(".iand");
    if (conv) conv_neurons += p.neurons;
    // A block's connection takes its main chain and its shortcut: two inputs of fan-in 2.
    if (p.name.ends_with(".add")) {
      EXPECT_EQ(p.fan_in, 2) << p.name;
      EXPECT_EQ(p.inputs.size(), 2u) << p.name;
    }
  }
  EXPECT_EQ(conv_neurons, size.spiking_neurons);
  EXPECT_EQ(graph.populations.back().name, "heads");
  EXPECT_EQ(graph.populations.back().neurons, size.head_neurons);
  // Hops: stem, pooling, each bottleneck's 3 convolutions and its connection, final, heads.
  EXPECT_EQ(graph.depth, 1 + 1 + static_cast<int>(net.blocks.size()) * (3 + 1) + 2);

  SPoseNetwork broken = net;
  broken.final_conv.weights.pop_back();
  EXPECT_TRUE(Populations(broken).populations.empty());
}

TEST(SPose, TheSmallDefaultRunsOnASensorSizedStack) {
  // The built-in scene's DAVIS346 pooled by 4: 87 x 65.
  const SPoseNetwork small =
      SmallSPose({.input_height = 65, .input_width = 87, .input_pool = 4, .landmarks = 16});
  ASSERT_TRUE(ValidateNetwork(small).ok()) << ValidateNetwork(small);
  const NetworkSize size = SizeOf(small);
  EXPECT_EQ(size.weight_layers, 1 + 6 + 2 + 1 + 2);
  SPoseCpuExecutor executor(small);
  Stack stack = RandomStack(5, 260, 346);
  absl::StatusOr<SPoseOutput> out = executor.Run(stack.view);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->landmarks.size(), 16u);
  EXPECT_EQ(out->x_logits.size(), 16u * 174u);
  EXPECT_EQ(out->y_logits.size(), 16u * 130u);
}

std::string ModelDir(const std::string& name) {
  const std::string dir = test_support::ProcessTempPath("spose_model_" + name);
  std::filesystem::remove_all(dir);
  return dir;
}

TEST(SPoseModelFile, SavesAndLoadsTheSameNetwork) {
  SPoseModel model{RandomNetwork(3, Connect::kIand, /*max_pool=*/true), {{"camera", "test"}}};
  const std::string dir = ModelDir("round_trip");
  ASSERT_TRUE(SaveModel(model, dir).ok());
  absl::StatusOr<SPoseModel> loaded = LoadModel(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->metadata["camera"], "test");
  const SPoseNetwork& a = model.network;
  const SPoseNetwork& b = loaded->network;
  EXPECT_EQ(b.stem.weights, a.stem.weights);
  EXPECT_EQ(b.blocks[1].downsample.weights, a.blocks[1].downsample.weights);
  EXPECT_EQ(b.blocks[0].connect, Connect::kIand);
  EXPECT_TRUE(b.stem_max_pool);
  EXPECT_EQ(b.heads.y_bias, a.heads.y_bias);
  Stack stack = RandomStack(9, 24, 32);
  SPoseCpuExecutor ea(a), eb(b);
  EXPECT_EQ(ea.Run(stack.view)->x_logits, eb.Run(stack.view)->x_logits);
  EXPECT_EQ(b.neuron, Neuron::kIntegrateAndFire);
  // The neuron kind survives the round trip (a ReLU network needs ADD blocks).
  SPoseModel relu{RandomNetwork(3, Connect::kAdd), {}};
  relu.network.neuron = Neuron::kRelu;
  ASSERT_TRUE(SaveModel(relu, dir).ok());
  absl::StatusOr<SPoseModel> relu_loaded = LoadModel(dir);
  ASSERT_TRUE(relu_loaded.ok()) << relu_loaded.status();
  EXPECT_EQ(relu_loaded->network.neuron, Neuron::kRelu);
}

TEST(SPoseModelFile, BadFilesGetClearErrors) {
  SPoseModel model{RandomNetwork(1, Connect::kAdd), {}};
  const std::string dir = ModelDir("bad");
  EXPECT_EQ(LoadModel(dir).status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(SaveModel(model, dir).ok());
  const std::string weights = dir + "/weights.bin", manifest = dir + "/model.json";
  const auto size = std::filesystem::file_size(weights);
  // Truncated and over-long weights.
  std::filesystem::resize_file(weights, size - 4);
  absl::Status status = LoadModel(dir).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("weights.bin holds"), std::string::npos) << status;
  std::filesystem::resize_file(weights, size + 4);
  EXPECT_FALSE(LoadModel(dir).ok());
  std::filesystem::resize_file(weights, size);
  ASSERT_TRUE(LoadModel(dir).ok());
  // Edits of the manifest.
  nlohmann::json doc = nlohmann::json::parse(std::ifstream(manifest));
  const auto rewrite = [&](const nlohmann::json& edited) {
    std::ofstream(manifest, std::ios::trunc) << edited.dump();
    return LoadModel(dir).status();
  };
  nlohmann::json edited = doc;
  edited["format"] = "something-else";
  EXPECT_NE(rewrite(edited).message().find("format"), std::string::npos);
  edited = doc;
  edited["tensors"][2]["name"] = "renamed";
  EXPECT_NE(rewrite(edited).message().find("tensor 2"), std::string::npos);
  edited = doc;
  edited["blocks"][0]["main"][0]["out"] = 1 << 24;  // absurd: caught before allocating
  EXPECT_EQ(rewrite(edited).code(), absl::StatusCode::kInvalidArgument);
  edited = doc;
  edited["blocks"][0]["connect"] = "or";
  EXPECT_NE(rewrite(edited).message().find("connect"), std::string::npos);
  edited = doc;
  edited["input"].erase("frames");
  EXPECT_NE(rewrite(edited).message().find("frames"), std::string::npos);
  std::ofstream(manifest, std::ios::trunc) << "{not json";
  EXPECT_EQ(LoadModel(dir).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace neuropose::spose
