#include "backends/loihi2/loihi2_executor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "backends/cpu/cpu_executor.h"
#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/fixed_point.h"
#include "backends/loihi2/hypothesis_lanes.h"
#include "backends/loihi2/loihi2_backend.h"
#include "backends/loihi2/loihi2_options.h"
#include "eval/fresh_dataset.h"
#include "eval/loihi_experiment.h"
#include "geometry/metrics.h"
#include "neuropnp/solver.h"
#include "tests/shared_data.h"
#include "tests/test_scenes.h"

namespace neuropose::backends::loihi2 {
namespace {

using test_support::SatelliteInstance;

// A short schedule: L hypotheses of K inverse iterations of G gradient steps.
neuropnp::NeuroPnPOptions Schedule(int hypotheses, int inverse_iterations, int gradient_steps) {
  neuropnp::NeuroPnPOptions options;
  options.hypotheses = hypotheses;
  options.inverse_iterations = inverse_iterations;
  options.gradient_steps = gradient_steps;
  return options;
}

TEST(FixedPoint, QuantizeSharesOneExponentAndKeepsTheLargestValue) {
  OverflowCounts counts;
  const QuantizedWeights q = QuantizeWeights({0.18, -0.05, 0.001, 0.0}, 8, counts);
  EXPECT_EQ(q.exponent, -9);  // 0.18 / 2^-9 = 92.2 <= 127
  EXPECT_EQ(q.mantissas, (std::vector<int32_t>{92, -26, 1, 0}));
  EXPECT_EQ(counts.total(), 0);
  for (size_t i = 0; i < q.mantissas.size(); ++i) {
    EXPECT_LE(std::abs(q.mantissas[i]), 127);
  }
}

TEST(FixedPoint, SaturateAndWrapCountWhatTheyClip) {
  OverflowCounts counts;
  EXPECT_EQ(Saturate(5, 24, counts), 5);
  EXPECT_EQ(Saturate(int64_t{1} << 30, 24, counts), (int64_t{1} << 23) - 1);
  EXPECT_EQ(Saturate(-(int64_t{1} << 30), 24, counts), -((int64_t{1} << 23) - 1));
  EXPECT_EQ(counts.state_saturations, 2);
  EXPECT_EQ(Wrap((int64_t{1} << 23) + 5, 24, counts), -(int64_t{1} << 23) + 5);
  EXPECT_EQ(Wrap(-7, 24, counts), -7);
  EXPECT_EQ(counts.accumulator_wraps, 1);
}

TEST(FixedPoint, ShiftRoundsToNearest) {
  EXPECT_EQ(ShiftBy(5, 2), 20);
  EXPECT_EQ(ShiftBy(5, -1), 3);    // 2.5 -> 3
  EXPECT_EQ(ShiftBy(-5, -1), -2);  // -2.5 -> -2 (half up)
  EXPECT_EQ(ShiftBy(6, -2), 2);    // 1.5 -> 2
  EXPECT_EQ(ShiftBy(-6, -2), -1);
}

// Found by the API fuzzer: an extreme problem gave a weight exponent of -106.
TEST(FixedPoint, ShiftsPastTheWordStayDefined) {
  EXPECT_EQ(ShiftBy(123456789, -106), 0);
  EXPECT_EQ(ShiftBy(-123456789, -64), 0);
  EXPECT_EQ(ShiftBy(INT64_MIN, -63), -1);  // -1 exactly
  EXPECT_EQ(ShiftBy(INT64_MIN, -64), 0);   // -1/2 rounds half up
  EXPECT_EQ(ShiftBy(INT64_MAX, -1), int64_t{1} << 62);
  EXPECT_EQ(ShiftBy(int64_t{1} << 40, 30), INT64_MAX);
  EXPECT_EQ(ShiftBy(-(int64_t{1} << 40), 30), INT64_MIN);
  EXPECT_EQ(ShiftBy(3, 70), INT64_MAX);
  EXPECT_EQ(ShiftBy(0, 70), 0);
  EXPECT_EQ(ShiftBy(-3, 61), -3 * (int64_t{1} << 61));
  EXPECT_EQ(ShiftBy(4, 61), INT64_MAX);
  EXPECT_EQ(SaturatingAdd(INT64_MAX, INT64_MAX), INT64_MAX);  // two saturated slices
  EXPECT_EQ(SaturatingAdd(INT64_MIN, -1), INT64_MIN);
  EXPECT_EQ(SaturatingAdd(5, -7), -2);
}

// Two 8-bit slices carry a weight group to ~15 significant bits: the second slice holds the
// first's rounding residual with its own, 8 smaller exponent.
TEST(FixedPoint, WeightSlicesCarryTheResidual) {
  OverflowCounts counts;
  const std::vector<double> values = {1.4142, -0.7071, 0.0123, 0.0};
  const SlicedWeights one = QuantizeWeightSlices(values, 8, 1, counts);
  const SlicedWeights two = QuantizeWeightSlices(values, 8, 2, counts);
  ASSERT_EQ(two.slices.size(), 2u);
  EXPECT_EQ(two.slices[0].mantissas, one.slices[0].mantissas);
  EXPECT_EQ(two.slices[0].exponent, -6);  // 1.4142 / 2^-6 = 90.5 <= 127
  EXPECT_LE(two.slices[1].exponent, two.slices[0].exponent - 7);
  EXPECT_EQ(counts.total(), 0);
  for (size_t i = 0; i < values.size(); ++i) {
    EXPECT_LE(std::fabs(one.Value(i) - values[i]), std::ldexp(1.0, -7));  // half an LSB, 2^-6
    EXPECT_LE(std::fabs(two.Value(i) - values[i]), std::ldexp(1.0, -14));
  }
  // SlicedDot sums the slices: (1.4142, -0.7071) . (2^20, 2^20) in units of 2^0.
  const std::array<int64_t, 2> x = {int64_t{1} << 20, int64_t{1} << 20};
  EXPECT_NEAR(static_cast<double>(SlicedDot(two, 0, x, 2, 0)), (1.4142 - 0.7071) * 0x1p20, 80);
  EXPECT_GT(std::fabs(static_cast<double>(SlicedDot(one, 0, x, 2, 0)) - (1.4142 - 0.7071) * 0x1p20),
            1000);
}

// The step sizes as neuron-program multipliers: 8 significant bits, rounded to nearest, where the
// paper's ceil(0.005 2^10) = 6 is 17% off.
TEST(FixedPoint, NormalizedMultiplierKeepsItsBits) {
  const Multiplier alpha = NormalizedMultiplier(0.005, 8);
  EXPECT_EQ(alpha.mantissa, 164);  // 0.005 2^15 = 163.84
  EXPECT_EQ(alpha.shift, 15);
  EXPECT_NEAR(alpha.value() / 0.005, 1.0, 1.0 / 256);
  const Multiplier beta = NormalizedMultiplier(0.1 / 100, 8);
  EXPECT_GE(beta.mantissa, 128);
  EXPECT_LT(beta.mantissa, 256);
  EXPECT_NEAR(beta.value() / 0.001, 1.0, 1.0 / 256);
  const Multiplier up = NormalizedMultiplier(0.99999, 8);  // rounds up to 2^8: renormalized
  EXPECT_EQ(up.mantissa, 128);
  EXPECT_EQ(up.shift, 7);
}

TEST(FixedPoint, InverseSqrtWithoutDivision) {
  const InverseSqrt inverse_sqrt(256, 2);
  for (double x : {1.0, 2.0, 3.0, 12345.0, 4.3e9, 2.8e14}) {
    const double expected = std::ldexp(1.0, 40) / std::sqrt(x);
    EXPECT_NEAR(static_cast<double>(inverse_sqrt(static_cast<uint64_t>(x), 40)) / expected, 1.0,
                1e-6 + 1.0 / expected)
        << x;
  }
  EXPECT_EQ(inverse_sqrt(0, 40), 0);
}

// Noise-free, 30% outliers, the paper's CPU schedule: in 8-bit weights the factored layout finds
// about as many true inliers as the float emulation; the paper's dense layout loses many (where
// its Loihi run lost accuracy).
TEST(Loihi2Executor, FactoredEightBitWeightsFindTheInliers) {
  HardwareProfile profile;
  profile.datapath.weight_slices = 1;  // one 8-bit group per weight, as the paper's chip
  int factored_true = 0, dense_true = 0, float_true = 0, exact = 0;
  for (uint64_t seed : {21, 22, 23}) {
    const auto instance = SatelliteInstance(0.3, 0.0, seed, 3.0);
    const auto network = neuropnp::BuildNetwork(instance.problem, {}).value();
    Loihi2Executor factored(network, profile, neuropnp::SynapseLayout::kFactored);
    Loihi2Executor dense(network, profile, neuropnp::SynapseLayout::kPaperDense);
    const auto a = neuropnp::SolveNeuroPnP(network, instance.problem, factored).value();
    const auto b = neuropnp::SolveNeuroPnP(network, instance.problem, dense);
    cpu::CpuExecutor float_executor(network);
    const auto c = neuropnp::SolveNeuroPnP(network, instance.problem, float_executor).value();
    for (int i : c.inliers) float_true += !instance.is_outlier[static_cast<size_t>(i)];
    for (int i : a.inliers) factored_true += !instance.is_outlier[static_cast<size_t>(i)];
    if (b.ok()) {
      for (int i : b->inliers) dense_true += !instance.is_outlier[static_cast<size_t>(i)];
    }
    exact += geometry::RotationErrorDeg(a.pose.R, instance.truth.R) < 1e-4;  // EPnP refit
    // Saturations happen (hypotheses from too few gates diverge) but stay rare.
    EXPECT_LT(factored.overflow().total(), a.work.neuron_updates_active / 100000);
  }
  // Measured on seeds 21-23: float 39 true inliers, factored 35 (90%), dense 16 (41%).
  EXPECT_GE(10 * factored_true, 8 * float_true);
  EXPECT_GE(exact, 2);
  EXPECT_LT(3 * dense_true, 2 * factored_true);
}

TEST(Loihi2Mapping, FactoredLayoutHasFewerNeuronsAndSynapses) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const int n = 15;
  const ChipMapping factored = MapNeuroPnP(n, profile, neuropnp::SynapseLayout::kFactored).value();
  const ChipMapping dense = MapNeuroPnP(n, profile, neuropnp::SynapseLayout::kPaperDense).value();
  EXPECT_EQ(factored.neurons, 13 * n + 15);
  EXPECT_EQ(dense.neurons, 16 * n + 15);
  // Two weight slices (the default) store every data synapse twice: 56N more factored (X~ 12,
  // u and v 8, alpha X~ 12, A_i 24), 168N more dense (sigma' 144, A_i 24).
  ASSERT_EQ(profile.datapath.weight_slices, 2);
  EXPECT_EQ(factored.synapses, 135 * n + 38);
  EXPECT_EQ(dense.synapses, 379 * n + 38);
  HardwareProfile one_slice = profile;
  one_slice.datapath.weight_slices = 1;
  EXPECT_EQ(MapNeuroPnP(n, one_slice, neuropnp::SynapseLayout::kFactored).value().synapses,
            79 * n + 38);
  EXPECT_EQ(MapNeuroPnP(n, one_slice, neuropnp::SynapseLayout::kPaperDense).value().synapses,
            211 * n + 38);
  EXPECT_GE(LargestFittingCorrespondences(profile, neuropnp::SynapseLayout::kFactored),
            LargestFittingCorrespondences(profile, neuropnp::SynapseLayout::kPaperDense));
  EXPECT_GE(ProblemsPerChip(n, profile, neuropnp::SynapseLayout::kFactored), 1);
}

TEST(Loihi2Executor, WorkCountsFollowTheLayout) {
  const HardwareProfile profile;
  const auto instance = SatelliteInstance(0.0, 0.0, 24);
  neuropnp::NeuroPnPOptions options;
  options.inverse_iterations = 2;
  options.gradient_steps = 10;
  const auto network = neuropnp::BuildNetwork(instance.problem, options).value();
  Loihi2Executor factored(network, profile, neuropnp::SynapseLayout::kFactored);
  Loihi2Executor dense(network, profile, neuropnp::SynapseLayout::kPaperDense);
  const int n = network.correspondences;
  EXPECT_EQ(factored.topology().neurons(), 13 * n + 15);
  EXPECT_EQ(dense.topology().neurons(), 16 * n + 15);
  const neuropnp::PoseRequest request{std::vector<uint8_t>(static_cast<size_t>(n), 1), {}};
  const auto f = factored.GeneratePoses({&request, 1}).front();
  const auto d = dense.GeneratePoses({&request, 1}).front();
  // 20 gradient steps: 4 hops each when factored, 2 in the paper's layout; plus 2 installs.
  EXPECT_EQ(f.work.time_steps, 20 * 4 + 2);
  EXPECT_EQ(d.work.time_steps, 20 * 2 + 2);
  EXPECT_LT(f.work.synaptic_ops, d.work.synaptic_ops);
}

// The state width is real: a norm the 24-bit states cannot hold saturates, and the executor says
// how often instead of silently returning garbage.
// A theta that collapses to 0 installs nothing new: like cpu, the executor keeps the last bias,
// counts the iteration and books its install, then ends the hypothesis.
TEST(Loihi2Executor, ACollapsedThetaCountsItsLastIterationAsCpuDoes) {
  const HardwareProfile profile;
  const auto instance = SatelliteInstance(0.0, 0.0, 24);
  neuropnp::NeuroPnPOptions options;
  options.inverse_iterations = 3;
  options.gradient_steps = 10;
  const auto network = neuropnp::BuildNetwork(instance.problem, options).value();
  const int n = network.correspondences;
  // From p = 0 every input is 0: theta stays 0 through the first iteration's steps.
  const neuropnp::PoseRequest request{std::vector<uint8_t>(static_cast<size_t>(n), 1),
                                      geometry::Vector12d::Zero()};
  Loihi2Executor loihi(network, profile, neuropnp::SynapseLayout::kPaperDense);
  backends::cpu::CpuExecutor cpu(network, backends::cpu::Stepping::kNeuronByNeuron);
  const auto on_chip = loihi.GeneratePoses({&request, 1}).front();
  const auto on_cpu = cpu.GeneratePoses({&request, 1}).front();
  EXPECT_EQ(on_chip.inverse_iterations, 1);
  EXPECT_EQ(on_cpu.inverse_iterations, 1);
  EXPECT_EQ(on_chip.gradient_steps, on_cpu.gradient_steps);
  EXPECT_EQ(on_chip.work.time_steps, on_cpu.work.time_steps);  // 10 steps of 2 hops + 1 install
  EXPECT_EQ(on_chip.work.time_steps, 10 * 2 + 1);
}

TEST(Loihi2Executor, OverflowIsCountedAndReported) {
  HardwareProfile profile;
  profile.datapath.state_headroom_bits = -6;  // leave theta no room above 2^-6 M
  const auto instance = SatelliteInstance(0.3, 0.0, 25);
  neuropnp::NeuroPnPOptions options = Schedule(3, 2, 20);
  const auto network = neuropnp::BuildNetwork(instance.problem, options).value();
  Loihi2Executor executor(network, profile);
  (void)neuropnp::SolveNeuroPnP(network, instance.problem, executor);
  EXPECT_GT(executor.overflow().state_saturations, 0);
}

// A gross outlier (a 2D point at 10^6 px, a 3D point at 10^9) is clipped before the shared
// weight exponent is chosen, so the rest keep their precision and the pose is found; a
// threshold past the datapath's range is held at its top and accepts every correspondence,
// as on the float backend.
TEST(Loihi2Executor, GrossOutliersAndHugeThresholdsAreHeldInRange) {
  const HardwareProfile profile;
  const auto solve = [&](const eval::PnPInstance& instance) {
    const auto network = neuropnp::BuildNetwork(instance.problem, Schedule(20, 10, 50)).value();
    Loihi2Executor executor(network, profile);
    auto solved = neuropnp::SolveNeuroPnP(network, instance.problem, executor);
    return std::make_pair(std::move(solved), executor.overflow());
  };
  // The same correspondence as a plain outlier, 300 px off: the reference.
  auto moderate = SatelliteInstance(0.0, 0.5, 27, 3.0);
  moderate.problem.points2d[0] += Eigen::Vector2d(300, 300);
  const auto [reference, reference_overflow] = solve(moderate);
  ASSERT_TRUE(reference.ok()) << reference.status();
  for (const bool far_3d : {false, true}) {
    auto instance = SatelliteInstance(0.0, 0.5, 27, 3.0);
    if (far_3d) {
      instance.problem.points3d[0] = Eigen::Vector3d(1e9, 0, 0);
    } else {
      instance.problem.points2d[0] = Eigen::Vector2d(1e6, 1e6);
    }
    const auto [solved, overflow] = solve(instance);
    // Before: 3 inliers and a pose 2.5x too close (2D), or no hypothesis at all (3D).
    ASSERT_TRUE(solved.ok()) << solved.status();
    EXPECT_GE(solved->inliers.size() + 2, reference->inliers.size()) << far_3d;
    EXPECT_EQ(std::count(solved->inliers.begin(), solved->inliers.end(), 0), 0) << far_3d;
    EXPECT_LT(geometry::RotationErrorDeg(solved->pose.R, instance.truth.R), 2.0) << far_3d;
    EXPECT_GT(overflow.weight_clips, 0);
  }
  auto instance = SatelliteInstance(0.0, 0.5, 28, 1e9);
  const auto network = neuropnp::BuildNetwork(instance.problem, Schedule(5, 5, 50)).value();
  Loihi2Executor executor(network, profile);
  const auto solved = neuropnp::SolveNeuroPnP(network, instance.problem, executor);
  ASSERT_TRUE(solved.ok()) << solved.status();
  EXPECT_EQ(solved->inliers.size(), instance.problem.points2d.size());
}

TEST(Loihi2Executor, SameSeedSameResult) {
  const HardwareProfile profile;
  const auto instance = SatelliteInstance(0.3, 1.0, 26, 3.0);
  neuropnp::NeuroPnPOptions options = Schedule(10, 5, 50);
  options.seed = 9;
  const auto network = neuropnp::BuildNetwork(instance.problem, options).value();
  Loihi2Executor a(network, profile), b(network, profile);
  const auto ra = neuropnp::SolveNeuroPnP(network, instance.problem, a).value();
  const auto rb = neuropnp::SolveNeuroPnP(network, instance.problem, b).value();
  EXPECT_EQ(ra.p, rb.p);
  EXPECT_EQ(ra.inliers, rb.inliers);
  EXPECT_EQ(ra.work, rb.work);
}

// Halting in integers: the inner loop ends once theta and the norm have settled, the outer once
// p stops turning; each check is a booked time step.
TEST(Loihi2Executor, HaltingEndsSettledLoopsAndBooksItsChecks) {
  const HardwareProfile profile;
  const auto instance = SatelliteInstance(0.2, 0.5, 31, 3.0);
  neuropnp::NeuroPnPOptions options = Schedule(10, 20, 400);
  options.norm = 10;
  options.seed = 5;
  const auto fixed_net = neuropnp::BuildNetwork(instance.problem, options).value();
  options.halt_on_convergence = true;
  const auto halting_net = neuropnp::BuildNetwork(instance.problem, options).value();
  Loihi2Executor fixed(fixed_net, profile), halting(halting_net, profile);
  const auto a = neuropnp::SolveNeuroPnP(fixed_net, instance.problem, fixed).value();
  const auto b = neuropnp::SolveNeuroPnP(halting_net, instance.problem, halting).value();
  EXPECT_EQ(a.gradient_steps, 10 * 20 * 400);
  EXPECT_LT(b.gradient_steps, a.gradient_steps / 2);
  EXPECT_LT(b.work.time_steps, a.work.time_steps / 2);
  // Checks are steps of their own: more steps than the gradient steps' hops alone account for.
  int64_t hops = 0;
  for (const int64_t steps : b.hypothesis_steps) hops += steps;
  EXPECT_GT(hops, b.gradient_steps * 4 + 10 * (1 + 2));
  // Settled loops give the same consensus.
  EXPECT_EQ(b.inliers, a.inliers);
  EXPECT_LT(geometry::RotationErrorDeg(b.pose.R, a.pose.R), 0.5);
}

// Hypothesis lanes: copies of the network, each on cores of its own.
TEST(HypothesisLanes, MappingScalesWithTheLanesAndNamesTheLimit) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const ChipMapping one = MapNeuroPnP(15, profile, neuropnp::SynapseLayout::kFactored).value();
  const ChipMapping five = MapNeuroPnP(15, profile, neuropnp::SynapseLayout::kFactored, 5).value();
  EXPECT_EQ(five.lanes, 5);
  EXPECT_EQ(five.cores, 5 * one.cores);
  EXPECT_EQ(five.neurons, 5 * one.neurons);
  EXPECT_EQ(five.synapses, 5 * one.synapses);
  EXPECT_NEAR(five.busiest_neuron_share, one.busiest_neuron_share / 5, 1e-12);
  EXPECT_NEAR(five.busiest_synapse_share, one.busiest_synapse_share / 5, 1e-12);
  EXPECT_GE(five.tiles, one.tiles);
  const int most = MaxHypothesisLanes(15, profile, neuropnp::SynapseLayout::kFactored);
  EXPECT_EQ(most, ProblemsPerChip(15, profile, neuropnp::SynapseLayout::kFactored));
  EXPECT_GE(most, 10);
  const absl::Status beyond =
      MapNeuroPnP(15, profile, neuropnp::SynapseLayout::kFactored, most + 1).status();
  EXPECT_EQ(beyond.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(beyond.message().find("hypothesis lanes"), std::string::npos) << beyond;
  EXPECT_EQ(MapNeuroPnP(15, profile, neuropnp::SynapseLayout::kFactored, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(HypothesisLanes, RoundsOfLanesTakeTheLongestHypothesisEach) {
  const HardwareProfile profile;
  const auto instance = SatelliteInstance(0.3, 1.0, 26, 3.0);
  neuropnp::NeuroPnPOptions options = Schedule(20, 3, 20);
  options.local_optimization = true;
  const auto network = neuropnp::BuildNetwork(instance.problem, options).value();
  Loihi2Executor executor(network, profile);
  const auto result = neuropnp::SolveNeuroPnP(network, instance.problem, executor).value();
  ASSERT_EQ(result.hypothesis_steps.size(), 20u);
  int64_t sum = result.local_optimization_steps;
  for (const int64_t steps : result.hypothesis_steps) sum += steps;
  EXPECT_EQ(sum, result.work.time_steps);  // every step is a round's or local optimization's
  const int neurons = executor.topology().neurons();
  EXPECT_EQ(LanedWork(result, 1, neurons), result.work);
  // A fixed schedule: every hypothesis takes as long, so 8 lanes need ceil(20 / 8) = 3 rounds.
  const int64_t per_hypothesis = result.hypothesis_steps.front();
  const cost::WorkCounts laned = LanedWork(result, 8, neurons);
  EXPECT_EQ(laned.time_steps, 3 * per_hypothesis + result.local_optimization_steps);
  EXPECT_EQ(laned.synaptic_ops, result.work.synaptic_ops);
  EXPECT_EQ(laned.spikes, result.work.spikes);
  EXPECT_EQ(laned.neuron_updates_active, result.work.neuron_updates_active);
  EXPECT_EQ(laned.neuron_updates_active + laned.neuron_updates_inactive,
            laned.time_steps * 8 * neurons);
}

TEST(HypothesisLanes, BackendPricesTheSameSolveFasterOnSpareCores) {
  const auto instance = SatelliteInstance(0.3, 1.0, 26, 3.0);
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const neuropnp::NeuroPnPOptions options = Loihi2PaperOptions(profile);  // L 100
  const SolveResult one = Loihi2Backend(options, profile).Solve(instance.problem, 4).value();
  const SolveResult ten = Loihi2Backend(options, profile, neuropnp::SynapseLayout::kFactored, 10)
                              .Solve(instance.problem, 4)
                              .value();
  const SolveResult fill = Loihi2Backend(options, profile, neuropnp::SynapseLayout::kFactored, 0)
                               .Solve(instance.problem, 4)
                               .value();
  ASSERT_TRUE(one.chip && ten.chip && fill.chip);
  // The same hypotheses, so the same answer.
  EXPECT_EQ(ten.inliers, one.inliers);
  EXPECT_EQ(ten.pose.R, one.pose.R);
  EXPECT_EQ(one.chip->lanes, 1);
  EXPECT_EQ(ten.chip->lanes, 10);
  EXPECT_EQ(fill.chip->lanes, MaxHypothesisLanes(15, profile, neuropnp::SynapseLayout::kFactored));
  EXPECT_EQ(ten.chip->cores, 10 * one.chip->cores);
  // 10 rounds instead of 100: a tenth of the steps; the barrier spans more tiles, so a little
  // more than a tenth of the time.
  EXPECT_EQ(ten.chip->time_steps * 10, one.chip->time_steps);
  EXPECT_LT(ten.chip->chip_time_s, one.chip->chip_time_s / 8);
  EXPECT_GT(ten.chip->chip_time_s, one.chip->chip_time_s / 10 * 0.99);
  // The same events; the idle lanes' neurons are serviced too.
  EXPECT_GE(ten.chip->dynamic_energy_j, one.chip->dynamic_energy_j * 0.99);
  EXPECT_LT(ten.chip->dynamic_energy_j, one.chip->dynamic_energy_j * 1.5);
  EXPECT_LT(fill.chip->chip_time_s, ten.chip->chip_time_s);
  EXPECT_EQ(ten.chip->problems_per_chip, one.chip->problems_per_chip / 10);
  // An adaptive stop mid-round is not a schedule of lanes.
  neuropnp::NeuroPnPOptions adaptive = options;
  adaptive.adaptive_hypotheses = true;
  EXPECT_EQ(Loihi2Backend(adaptive, profile, neuropnp::SynapseLayout::kFactored, 10)
                .Solve(instance.problem, 4)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Loihi2Backend(options, profile, neuropnp::SynapseLayout::kFactored, 16)
                .Solve(instance.problem, 4)
                .status()
                .code(),
            absl::StatusCode::kResourceExhausted);
}

// The paper's Loihi experiment, hypothesis by hypothesis: loihi2 and float cpu at the same
// (Loihi) settings, from the same gates. With two weight slices and 8-bit step mantissas the
// integer datapath gives the float inlier set almost always (measured on instances 0-3: 1 of
// 800 hypotheses differs, mean angle 0.009 deg between the p); with the paper's datapath (one
// 8-bit group per weight, alpha_bar = ceil(alpha 2^10)) 524 of 800 differ. Pose generation
// never saturates: the saturations a solve reports are verification's residual neurons clipping
// residuals far above the threshold (hypotheses from few gates), which change no verdict.
TEST(Loihi2Executor, AgreesWithFloatOnTheIntegerInstances) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  HardwareProfile paper = profile;
  paper.datapath.weight_slices = 1;
  paper.datapath.step_mantissa_bits = 0;
  const eval::LoihiExperimentConfig config;
  int hypotheses = 0, differ = 0, paper_differ = 0;
  int64_t generation_saturations = 0;
  double angle = 0;
  for (int index = 0; index < 4; ++index) {
    const eval::PnPInstance instance = eval::MakeIntegerInstance(config, index);
    neuropnp::NeuroPnPOptions options = Loihi2PaperOptions(profile);
    options.seed = eval::LoihiSolverSeed(config, index, 0);
    const auto network = neuropnp::BuildNetwork(instance.problem, options).value();
    cpu::CpuExecutor reference(network, cpu::Stepping::kNeuronByNeuron);
    Loihi2Executor loihi(network, profile), loihi_paper(network, paper);
    for (int h = 0; h < 200; ++h) {
      const neuropnp::PoseRequest request{reference.Sample(), {}};
      const auto f = reference.GeneratePoses({&request, 1}).front();
      const int64_t before = loihi.overflow().state_saturations;
      const auto l = loihi.GeneratePoses({&request, 1}).front();
      generation_saturations += loihi.overflow().state_saturations - before;
      const auto lp = loihi_paper.GeneratePoses({&request, 1}).front();
      const std::vector<int> expected = reference.Verify(f.p).inliers;
      differ += loihi.Verify(l.p).inliers != expected;
      paper_differ += loihi_paper.Verify(lp.p).inliers != expected;
      angle += std::acos(std::min(1.0, std::fabs(f.p.normalized().dot(l.p.normalized()))));
      ++hypotheses;
    }
    EXPECT_EQ(loihi.overflow().weight_clips, 0) << index;
  }
  EXPECT_EQ(generation_saturations, 0);
  EXPECT_LE(differ, hypotheses / 50);
  EXPECT_LT(angle / hypotheses * 180 / M_PI, 0.05);
  EXPECT_GE(paper_differ, hypotheses / 4);
}

}  // namespace
}  // namespace neuropose::backends::loihi2

namespace neuropose::backends::loihi2 {
namespace {

// v2 on the integer datapath (loihi2_executor.h): exact m-samples from the neurons' generators,
// heavy-ball hypotheses close to cpu's from the same gates, exact noise-free poses.
TEST(Loihi2ExecutorV2, SamplesExactlyMAndFollowsTheFloatDynamics) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const auto instance = test_support::SatelliteInstance(0.0, 0.0, 5);
  neuropnp::NeuroPnPOptions options = Loihi2V2Options(profile);
  options.halt_on_convergence = false;  // same schedule on both: K G steps
  const neuropnp::NeuroPnPNetwork network =
      neuropnp::BuildNetwork(instance.problem, options).value();
  for (auto layout : {neuropnp::SynapseLayout::kFactored, neuropnp::SynapseLayout::kPaperDense}) {
    Loihi2Executor chip(network, profile, layout);
    cpu::CpuExecutor reference(network, cpu::Stepping::kNeuronByNeuron);
    int compared = 0;
    for (int k = 0; k < 16; ++k) {
      const neuropnp::PoseRequest request{chip.Sample(), std::nullopt};
      ASSERT_EQ(std::count(request.gates.begin(), request.gates.end(), 1), 6);
      const auto a = chip.GeneratePoses({&request, 1}).front();
      const auto b = reference.GeneratePoses({&request, 1}).front();
      EXPECT_EQ(a.gradient_steps, b.gradient_steps);
      EXPECT_NEAR(a.p.norm(), options.norm, 1e-3 * options.norm);
      // Samples with a gap above the band's edge converge (network.h); nearly degenerate ones
      // converge on neither datapath.
      const geometry::Matrix12d Q = neuropnp::SumGatedBlocks(network, request.gates);
      const Eigen::SelfAdjointEigenSolver<geometry::Matrix12d> eigen(Q);
      const double bound = Q.cwiseAbs().rowwise().sum().maxCoeff();
      if (eigen.eigenvalues()(1) - eigen.eigenvalues()(0) < options.momentum_gap * bound) continue;
      // The 8-bit weights perturb Q_z, and e_1 with it by about their error over the gap: the
      // hypotheses agree to 1e-3, and their inlier counts to one correspondence at the 2 px
      // threshold (a 6-point DLT puts some true inliers right at it).
      EXPECT_GT(std::abs(a.p.normalized().dot(b.p.normalized())), 1 - 1e-3)
          << static_cast<int>(layout) << " " << k;
      const auto on_chip = chip.Verify(a.p).inliers.size();
      const auto in_float = reference.Verify(b.p).inliers.size();
      EXPECT_LE(std::max(on_chip, in_float) - std::min(on_chip, in_float), 1u)
          << static_cast<int>(layout) << " " << k;
      ++compared;
    }
    EXPECT_GE(compared, 3) << static_cast<int>(layout);
  }
}

TEST(Loihi2ExecutorV2, NoiseFreeDataGiveTheExactPoseAndInliers) {
  const Loihi2Backend backend(Loihi2V2Options(), DefaultLoihi2Profile(),
                              neuropnp::SynapseLayout::kFactored, 1);
  for (uint64_t seed : {21, 22}) {
    const auto instance = test_support::SatelliteInstance(0.3, 0.0, seed);
    const SolveResult result = backend.Solve(instance.problem, seed).value();
    EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, instance.truth.R), 1e-5) << seed;
    std::vector<int> truth;
    for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
      if (!instance.is_outlier[i]) truth.push_back(static_cast<int>(i));
    }
    EXPECT_EQ(result.inliers, truth) << seed;
    ASSERT_TRUE(result.chip.has_value());
    EXPECT_GT(result.chip->time_steps, 0);
  }
}

// The class where the paper's network at its Loihi settings failed most: real FRESH geometry,
// sigma 2 px and 30% outliers anywhere in the 800 x 720 image (it passed 16 of 80; v2 80).
TEST(Loihi2ExecutorV2, RealFreshWithOutliersAnywhereStaysWithinFiveDegrees) {
  const std::string path = test_support::SharedDataPath("fresh/satty-4-far.json");
  if (path.empty()) GTEST_SKIP() << "fresh/satty-4-far.json of the shared data is not here";
  const eval::ObjectScene scene = eval::LoadFreshScene(path, 20).value();
  const Loihi2Backend backend(Loihi2V2Options(), DefaultLoihi2Profile(),
                              neuropnp::SynapseLayout::kFactored, 1);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 2);
  std::uniform_real_distribution<double> u(0, eval::kFreshImageWidth),
      v(0, eval::kFreshImageHeight);
  for (size_t k = 0; k < scene.poses.size(); ++k) {
    geometry::PnPProblem problem;
    problem.camera = scene.camera;
    problem.points3d = scene.landmarks;
    problem.threshold_px = 6;
    problem.points2d = scene.keypoints[k];
    for (auto& x : problem.points2d) x += Eigen::Vector2d(noise(rng), noise(rng));
    std::vector<size_t> order(problem.points2d.size());
    std::iota(order.begin(), order.end(), size_t{0});
    std::shuffle(order.begin(), order.end(), rng);
    const auto outliers = static_cast<size_t>(std::lround(0.3 * static_cast<double>(order.size())));
    for (size_t i = 0; i < outliers; ++i) problem.points2d[order[i]] = {u(rng), v(rng)};
    const SolveResult result = backend.Solve(problem, k).value();
    EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, scene.poses[k].R), 5.0) << "pose " << k;
  }
}

}  // namespace
}  // namespace neuropose::backends::loihi2
