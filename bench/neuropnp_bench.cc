// Time per solve for every backend on the same instances, and the emulation's arithmetic
// throughput against this machine's fp64 peak. Run: tools/setup.sh bench
#include <algorithm>
#include <memory>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "backends/cpu/cpu_executor.h"
#include "backends/cpu/gradient_lanes.h"
#include "backends/registry.h"
#include "eval/instances.h"
#include "geometry/camera.h"
#include "neuropnp/network.h"

namespace neuropose {
namespace {

// FLOPs of one gradient step of a 12x12 system, the normalizer DESIGN.md Sec. 2 uses.
constexpr double kFlopsPerStep = 312;

std::vector<eval::PnPInstance> MakeInstances(int n, int count) {
  return eval::RandomCubeInstances(n, count, 1000 + n);
}

enum Config {
  kCpuPaper,
  kCpuHalting,
  kCpuFast,
  kOpencvEpnp,
  kOpencvLm,
  kLoihi2,
  kCpuV2,
  kOpencvP3p,
  kOpencvUsac,
  kOpengv,
};

std::unique_ptr<backends::PoseBackend> MakeConfigured(Config config) {
  backends::BackendConfig settings;
  switch (config) {
    case kCpuHalting:
      settings.neuropnp.halt_on_convergence = true;
      break;
    case kCpuFast:
      settings.neuropnp = neuropnp::FastOptions();
      break;
    case kCpuV2:
      settings.neuropnp = neuropnp::V2Options();
      break;
    default:
      break;
  }
  const char* name = config == kOpencvEpnp   ? "opencv-epnp"
                     : config == kOpencvLm   ? "opencv-lm"
                     : config == kOpencvP3p  ? "opencv-p3p"
                     : config == kOpencvUsac ? "opencv-usac"
                     : config == kOpengv     ? "opengv"
                     : config == kLoihi2     ? "loihi2"
                                             : "cpu";
  return *backends::MakeBackend(name, settings);
}

// Solves the instances round-robin on one backend; counters per solve.
void RunSolves(benchmark::State& state, Config config,
               const std::vector<eval::PnPInstance>& instances) {
  const std::unique_ptr<backends::PoseBackend> backend = MakeConfigured(config);
  size_t k = 0;
  int64_t steps = 0, time_steps = 0, hypotheses = 0, posed = 0;
  for (auto _ : state) {
    auto result = backend->Solve(instances[k % instances.size()].problem, k);
    if (result.ok() && result->network) {
      steps += result->network->gradient_steps;
      time_steps += result->network->work.time_steps;
      hypotheses += result->hypotheses + result->network->local_optimization_rounds;
      ++posed;
    }
    benchmark::DoNotOptimize(result);
    ++k;
  }
  // Per solve that found a pose (a NOT_FOUND reports no counts); and how many did not.
  const double solved = static_cast<double>(std::max<int64_t>(posed, 1));
  state.counters["grad_steps_per_solve"] = benchmark::Counter(static_cast<double>(steps) / solved);
  state.counters["hypotheses_per_solve"] =
      benchmark::Counter(static_cast<double>(hypotheses) / solved);
  state.counters["no_pose"] = benchmark::Counter(
      static_cast<double>(static_cast<int64_t>(k) - posed) / static_cast<double>(k));
  // The network's barrier-synchronized time steps emulated per second of wall time.
  state.counters["time_steps_per_s"] =
      benchmark::Counter(static_cast<double>(time_steps), benchmark::Counter::kIsRate);
}

void BM_Solve(benchmark::State& state) {
  const int n = static_cast<int>(state.range(1));
  RunSolves(state, static_cast<Config>(state.range(0)), MakeInstances(n, 8));
}

void SolveArguments(benchmark::internal::Benchmark* b) {
  for (int config : {kCpuPaper, kCpuHalting, kCpuFast, kOpencvEpnp, kOpencvLm, kLoihi2, kCpuV2}) {
    for (int n : {15, 25, 100}) b->Args({config, n});
  }
  b->ArgNames(
      {"config(0=cpu,1=cpu-halting,2=cpu-fast,3=opencv-epnp,4=opencv-lm,5=loihi2,6=cpu-v2)", "N"});
  b->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_Solve)->Apply(SolveArguments);

// v2 against every classical peer at 10, 30 and 50% outliers.
void BM_SolveAtOutlierRatio(benchmark::State& state) {
  const int n = static_cast<int>(state.range(1));
  const double eta = static_cast<double>(state.range(2)) / 100;
  RunSolves(state, static_cast<Config>(state.range(0)),
            eval::RandomCubeInstances(n, 8, 1000 + n, eta));
}

void OutlierRatioArguments(benchmark::internal::Benchmark* b) {
  for (int config : {kCpuV2, kOpencvEpnp, kOpencvLm, kOpencvP3p, kOpencvUsac, kOpengv}) {
    for (int n : {15, 25, 100}) {
      for (int eta : {10, 30, 50}) b->Args({config, n, eta});
    }
  }
  b->ArgNames({"config(6=cpu-v2,3=opencv-epnp,4=opencv-lm,7=opencv-p3p,8=opencv-usac,9=opengv)",
               "N", "outliers_pct"});
  b->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_SolveAtOutlierRatio)->Apply(OutlierRatioArguments);

// The distribution of gradient steps per v2 hypothesis at the FRESH setting (the built-in
// satellite, sigma 3 px, 30% outliers of 10-50 px): every hypothesis of 8 instances' solves.
void BM_V2StepsPerHypothesisFresh(benchmark::State& state) {
  std::vector<int64_t> steps;
  for (auto _ : state) {
    steps.clear();
    for (uint64_t seed = 0; seed < 8; ++seed) {
      const eval::ObjectScene scene = eval::BuiltinScene("fresh-satellite", 1, seed);
      std::mt19937_64 rng(seed);
      const eval::PnPInstance instance =
          eval::PerturbInstance(scene.camera, scene.landmarks, scene.keypoints.front(),
                                scene.poses.front(), eval::FreshSetting(), 0.3, rng);
      neuropnp::NeuroPnPOptions options = neuropnp::V2Options();
      options.seed = seed;
      const neuropnp::NeuroPnPNetwork network =
          neuropnp::BuildNetwork(instance.problem, options).value();
      backends::cpu::CpuExecutor executor(network);
      std::vector<neuropnp::PoseRequest> requests(64);
      for (auto& request : requests) request.gates = executor.Sample();
      for (const auto& hypothesis : executor.GeneratePoses(requests)) {
        steps.push_back(hypothesis.gradient_steps);
      }
    }
  }
  std::sort(steps.begin(), steps.end());
  const auto at = [&](double q) {
    return static_cast<double>(
        steps[static_cast<size_t>(q * static_cast<double>(steps.size() - 1))]);
  };
  state.counters["p10"] = at(0.1);
  state.counters["median"] = at(0.5);
  state.counters["p90"] = at(0.9);
  state.counters["max"] = at(1.0);
}
BENCHMARK(BM_V2StepsPerHypothesisFresh)->Unit(benchmark::kMillisecond)->Iterations(1);

// Gradient steps of 8 independent hypotheses per call, the fused executor's hot loop.
void BM_GradientSteps(benchmark::State& state) {
  auto lanes = std::make_unique<backends::cpu::GradientLanes>();
  *lanes = backends::cpu::GradientLanes{};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int l = 0; l < backends::cpu::kLanes; ++l) {
    for (int d = 0; d < 12; ++d) {
      for (int e = 0; e <= d; ++e) {
        const double value = 0.005 * (d == e ? 5 + u(rng) : 0.3 * u(rng));
        lanes->synapse[d * 12 + e][l] = lanes->synapse[e * 12 + d][l] = value;
      }
      lanes->theta[d][l] = 1 / std::sqrt(12.0);
      lanes->bias[d][l] = 0.005 / std::sqrt(12.0);
    }
    lanes->two_alpha[l] = 0.01;
  }
  const int steps = 1000;
  backends::cpu::BlockChange change;
  for (auto _ : state) {
    backends::cpu::StepGradientLanes(*lanes, steps, {0.1, 1.0}, change);
    benchmark::DoNotOptimize(lanes->theta[0][0]);
  }
  const double hypothesis_steps =
      static_cast<double>(state.iterations()) * steps * backends::cpu::kLanes;
  state.counters["steps_per_s"] = benchmark::Counter(hypothesis_steps, benchmark::Counter::kIsRate);
  state.counters["GFLOPs"] =
      benchmark::Counter(hypothesis_steps * kFlopsPerStep * 1e-9, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_GradientSteps);

// This core's fp64 FMA peak: 16 independent chains of 4-wide FMAs hide the FMA latency.
void BM_PeakFma(benchmark::State& state) {
  alignas(64) double acc[16][4];
  for (auto& chain : acc) {
    for (double& x : chain) x = 1.0;
  }
  const double m = 0.999999, c = 1e-7;
  const int iterations = 100000;
  for (auto _ : state) {
    for (int it = 0; it < iterations; ++it) {
      for (auto& chain : acc) {
        for (double& x : chain) x = x * m + c;
      }
    }
    benchmark::DoNotOptimize(acc);
  }
  state.counters["GFLOPs"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * iterations * 16 * 4 * 2 * 1e-9,
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PeakFma);

}  // namespace
}  // namespace neuropose

BENCHMARK_MAIN();
