// SPose's cpu executor on one core: a 50 ms stack of the built-in scene's events through the
// event-driven convolutions against im2col + Eigen GEMM of the same layers, with each layer's
// input sparsity and synaptic operations. The network: $NEUROPOSE_SPOSE_MODEL (a model
// directory) when set, else models/builtin when shipped, else the small default with random
// weights (labelled: spike rates then are not a trained network's). Then the loihi2 executor on
// the same stack, with its modeled chip time and energy.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <benchmark/benchmark.h>

#include "absl/strings/str_cat.h"
#include "backends/cpu/spose_cpu_executor.h"
#include "backends/loihi2/spose_loihi2_executor.h"
#include "events/event_stack.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"
#include "spose/architectures.h"
#include "spose/model_file.h"

namespace neuropose::spose {
namespace {

struct Fixture {
  SPoseNetwork network;
  std::string label;
  std::vector<float> stack_data;
  std::vector<int64_t> frame_events;
  events::EventStack stack;
};

const Fixture& Get() {
  static Fixture* f = [] {
    auto* made = new Fixture;
    const sim::Scene scene = sim::DefaultScene();
    const char* env = std::getenv("NEUROPOSE_SPOSE_MODEL");
    const std::string dir = env != nullptr ? env : std::string(NEUROPOSE_MODELS_DIR) + "/builtin";
    if (absl::StatusOr<SPoseModel> model = LoadModel(dir); model.ok()) {
      made->network = model->network;
      made->label = "trained model " + dir;
    } else {
      made->network = SmallSPose({.input_height = 65,
                                  .input_width = 87,
                                  .input_pool = 4,
                                  .landmarks = static_cast<int>(scene.landmarks.size())});
      std::mt19937 rng(1);
      std::normal_distribution<float> w(0.f, 0.25f);
      const auto fill = [&](ConvLayer& c) {
        for (float& v : c.weights) v = w(rng);
      };
      fill(made->network.stem);
      for (SewBlock& b : made->network.blocks) {
        for (ConvLayer& c : b.main) fill(c);
        if (b.has_downsample) fill(b.downsample);
      }
      fill(made->network.final_conv);
      made->label = "untrained small default, random weights";
    }
    // The stack ending at 500 ms of the built-in trajectory.
    events::CollectingSink sink;
    (void)sim::Simulate(scene, sim::SimulationOptions{}, sink, [](const sim::TruthRecord&) {});
    events::StackOptions options{.frame_us = 10'000,
                                 .frames = made->network.frames,
                                 .stride = 5,
                                 .sensor = {scene.camera.width, scene.camera.height},
                                 .origin_us = 0};
    events::EventStacker stacker(options, [&](const events::EventStack& s) {
      if (s.end_t_us != 500'000) return;
      made->stack_data.assign(s.data.begin(), s.data.end());
      made->frame_events.assign(s.frame_events.begin(), s.frame_events.end());
      made->stack = s;
    });
    stacker.OnEvents(sink.events);
    stacker.Finish();
    made->stack.data = made->stack_data;
    made->stack.frame_events = made->frame_events;
    return made;
  }();
  return *f;
}

void BM_SPoseStack(benchmark::State& state) {
  const Fixture& f = Get();
  const auto mode = state.range(0) == 0 ? backends::cpu::ConvMode::kEventDriven
                                        : backends::cpu::ConvMode::kDenseIm2col;
  backends::cpu::SPoseCpuExecutor executor(f.network, mode);
  absl::StatusOr<SPoseOutput> out;
  for (auto _ : state) {
    out = executor.Run(f.stack);
    benchmark::DoNotOptimize(out);
  }
  if (!out.ok()) {
    state.SkipWithError("run failed");
    return;
  }
  state.SetLabel(absl::StrCat(state.range(0) == 0 ? "event-driven, " : "im2col GEMM, ", f.label));
  state.counters["synaptic_ops"] = static_cast<double>(out->work.synaptic_ops);
  state.counters["spikes"] = static_cast<double>(out->work.spikes);
  static bool printed = false;  // the layer table once, not per repetition
  if (state.range(0) == 0 && !printed) {
    printed = true;
    std::printf("%s\n", f.label.c_str());
    for (const LayerActivity& layer : out->layers) {
      std::printf(
          "  %-22s neurons %8lld  input active %6.2f%%  spikes/neuron/frame %.3f  synaptic ops "
          "%lld\n",
          layer.name.c_str(), static_cast<long long>(layer.neurons),
          100.0 * static_cast<double>(layer.input_active) /
              static_cast<double>(std::max<int64_t>(layer.input_size, 1)),
          static_cast<double>(layer.spikes) /
              static_cast<double>(std::max<int64_t>(layer.neurons * f.network.frames, 1)),
          static_cast<long long>(layer.synaptic_ops));
    }
  }
}
BENCHMARK(BM_SPoseStack)->Arg(0)->Arg(1)->ArgName("dense")->Unit(benchmark::kMillisecond);

// The same stack on the loihi2 executor (integer datapath, emulated on this core), with the
// modeled chip time and energy per stack (= per pose's SPose stage) and the mapping's needs.
void BM_SPoseStackLoihi2(benchmark::State& state) {
  const Fixture& f = Get();
  absl::StatusOr<std::unique_ptr<backends::loihi2::SPoseLoihi2Executor>> executor =
      backends::loihi2::SPoseLoihi2Executor::Create(f.network);
  if (!executor.ok()) {
    state.SkipWithError(std::string(executor.status().message()).c_str());
    return;
  }
  absl::StatusOr<SPoseOutput> out;
  for (auto _ : state) {
    out = (*executor)->Run(f.stack);
    benchmark::DoNotOptimize(out);
  }
  if (!out.ok() || !out->chip) {
    state.SkipWithError("run failed");
    return;
  }
  const backends::loihi2::SPoseChipReport& report = (*executor)->chip_report();
  state.SetLabel(
      absl::StrCat("loihi2 emulation (modeled chip figures: ", report.profile, "), ", f.label));
  state.counters["chip_time_us"] = out->chip->chip_time_s * 1e6;
  state.counters["dynamic_uJ"] = out->chip->dynamic_energy_j * 1e6;
  state.counters["static_uJ"] = out->chip->static_energy_j * 1e6;
  state.counters["cores"] = report.cores;
  state.counters["chips"] = report.chips;
  state.counters["time_steps"] = static_cast<double>(out->chip->time_steps);
  state.counters["saturations"] = static_cast<double>(out->chip->saturations);
}
BENCHMARK(BM_SPoseStackLoihi2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace neuropose::spose

BENCHMARK_MAIN();
