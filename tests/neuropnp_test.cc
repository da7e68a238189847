#include <cmath>
#include <memory>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "backends/cpu/cpu_backend.h"
#include "backends/cpu/cpu_executor.h"
#include "backends/cpu/gradient_lanes.h"
#include "geometry/metrics.h"
#include "geometry/pose_recovery.h"
#include "neuropnp/network.h"
#include "neuropnp/solver.h"
#include "tests/test_scenes.h"

namespace neuropose::neuropnp {
namespace {

using backends::cpu::CpuBackend;
using backends::cpu::CpuExecutor;
using backends::cpu::Stepping;
using geometry::Matrix12d;
using geometry::Vector12d;
using test_support::SatelliteInstance;

std::vector<uint8_t> AllInliers(const eval::PnPInstance& instance) {
  std::vector<uint8_t> gates;
  for (bool outlier : instance.is_outlier) gates.push_back(outlier ? 0 : 1);
  return gates;
}

// The closed form of one inner loop with mu = 0 (DESIGN.md Sec. 2): theta = (Q + 2 lambda I)^-1 p
// with ||theta|| = M, lambda found by bisection on the (monotone) secular equation.
std::pair<Vector12d, double> ClosedFormEquilibrium(const Matrix12d& Q, const Vector12d& p,
                                                   double M) {
  Eigen::SelfAdjointEigenSolver<Matrix12d> eigen(Q);
  const Vector12d c = eigen.eigenvectors().transpose() * p;
  auto norm_at = [&](double lambda) {
    return (c.array() / (eigen.eigenvalues().array() + 2 * lambda)).matrix().norm();
  };
  double lo = -eigen.eigenvalues()(0) / 2 + 1e-12, hi = 1e6;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (norm_at(mid) > M ? lo : hi) = mid;
  }
  const double lambda = 0.5 * (lo + hi);
  const Vector12d theta = (Q + 2 * lambda * Matrix12d::Identity()).ldlt().solve(p);
  return {theta, lambda};
}

TEST(NeuronCount, IsSixteenNPlusFifteen) {
  for (int n : {6, 15, 25, 100}) {
    const NeuronCounts counts =
        Topology(n, SynapseLayout::kPaperDense, Verification::kAlgebraic).counts();
    EXPECT_EQ(counts.total(), 16 * n + 15);
    EXPECT_EQ(counts.pose_generation, 12 * n + 13);
    EXPECT_EQ(counts.verification, 3 * n + 1);
  }
}

TEST(GradientDynamics, EquilibriumMatchesTheClosedForm) {
  const auto instance = SatelliteInstance(0.0, 1.0, 11);
  const NeuroPnPNetwork network = BuildNetwork(instance.problem, NeuroPnPOptions{}).value();
  const NeuroPnPOptions& o = network.options;
  std::vector<uint8_t> gates(instance.problem.points2d.size(), 0);
  for (size_t i = 0; i < gates.size(); i += 2) gates[i] = 1;
  const Matrix12d Q = SumGatedBlocks(network, gates);
  // A bias near the DLT direction, as inverse iteration installs it. (Far from it, the paper's
  // explicit step can be unstable: see network.h on the curvature bound h > 4 beta M^2.)
  Eigen::SelfAdjointEigenSolver<Matrix12d> eigen(Q);
  const Vector12d p = (eigen.eigenvectors().col(0) + 0.3 * eigen.eigenvectors().col(1) +
                       0.2 * eigen.eigenvectors().col(5))
                          .normalized() *
                      o.norm;

  auto lanes = std::make_unique<backends::cpu::GradientLanes>();
  *lanes = backends::cpu::GradientLanes{};
  for (int d = 0; d < 12; ++d) {
    for (int e = 0; e < 12; ++e) lanes->synapse[d * 12 + e][0] = o.alpha * Q(d, e);
    lanes->theta[d][0] = p(d);
    lanes->bias[d][0] = o.alpha * p(d);
  }
  lanes->two_alpha[0] = 2 * o.alpha;
  backends::cpu::BlockChange change;
  backends::cpu::StepGradientLanes(*lanes, 40000, {o.beta, o.norm * o.norm}, change);
  Vector12d theta;
  for (int d = 0; d < 12; ++d) theta(d) = lanes->theta[d][0];
  const auto [expected_theta, expected_lambda] = ClosedFormEquilibrium(Q, p, o.norm);
  EXPECT_NEAR(lanes->lambda[0], expected_lambda, 1e-8);
  EXPECT_LT((theta - expected_theta).norm(), 1e-8);
  EXPECT_NEAR(theta.norm(), o.norm, 1e-9);
}

TEST(GradientDynamics, InverseIterationConvergesToTheDltSolution) {
  const auto instance = SatelliteInstance(0.3, 1.0, 12);
  const NeuroPnPNetwork network = BuildNetwork(instance.problem, NeuroPnPOptions{}).value();
  CpuExecutor executor(network);
  const PoseRequest request{AllInliers(instance), std::nullopt};
  const PoseHypothesis hypothesis = executor.GeneratePoses({&request, 1}).front();
  Eigen::SelfAdjointEigenSolver<Matrix12d> eigen(SumGatedBlocks(network, request.gates));
  EXPECT_GT(std::abs(hypothesis.p.dot(eigen.eigenvectors().col(0))), 1 - 1e-9);
  EXPECT_NEAR(hypothesis.p.norm(), 1.0, 1e-12);
  EXPECT_EQ(hypothesis.inverse_iterations, 50);
  EXPECT_EQ(hypothesis.gradient_steps, 50 * 1000);
}

TEST(CpuExecutor, FusedLanesStepTheSameNetworkAsNeuronByNeuron) {
  const auto instance = SatelliteInstance(0.3, 1.0, 13);
  for (int variant = 0; variant < 3; ++variant) {
    NeuroPnPOptions options;
    options.inverse_iterations = 4;
    options.gradient_steps = 300;
    options.halt_on_convergence = variant >= 1;
    options.scale_step_to_spectrum = variant == 2;
    options.inner_tolerance = 2e-2;
    const NeuroPnPNetwork network = BuildNetwork(instance.problem, options).value();
    CpuExecutor fused(network, Stepping::kFused);
    CpuExecutor reference(network, Stepping::kNeuronByNeuron);
    std::vector<PoseRequest> requests;
    for (int k = 0; k < 11; ++k) requests.push_back({fused.Sample(), std::nullopt});
    const auto a = fused.GeneratePoses(requests);
    const auto b = reference.GeneratePoses(requests);
    ASSERT_EQ(a.size(), b.size());
    for (size_t k = 0; k < a.size(); ++k) {
      EXPECT_LT((a[k].p - b[k].p).norm(), 1e-9) << variant << " " << k;
      EXPECT_EQ(a[k].gradient_steps, b[k].gradient_steps) << k;
      EXPECT_EQ(a[k].inverse_iterations, b[k].inverse_iterations) << k;
      EXPECT_EQ(a[k].work, b[k].work) << k;
    }
  }
}

TEST(CpuBackend, NoiseFreePaperSettingsRecoverThePoseAndTheInliers) {
  const CpuBackend backend{NeuroPnPOptions{}};
  for (uint64_t seed : {21, 22}) {
    const auto instance = SatelliteInstance(0.3, 0.0, seed);
    const backends::SolveResult result = backend.Solve(instance.problem, seed).value();
    EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, instance.truth.R), 1e-5);
    EXPECT_LT(geometry::RelativeTranslationError(result.pose.t, instance.truth.t), 1e-7);
    std::vector<int> truth;
    for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
      if (!instance.is_outlier[i]) truth.push_back(static_cast<int>(i));
    }
    EXPECT_EQ(result.inliers, truth);
    // Paper settings: L K G gradient steps, and the schedule's time steps.
    ASSERT_TRUE(result.network);
    EXPECT_EQ(result.hypotheses, 100);
    EXPECT_EQ(result.network->gradient_steps, 100LL * 50 * 1000);
    EXPECT_EQ(result.network->work.time_steps, 100LL * (1 + 50 * (2 * 1000 + 1) + 2));
    EXPECT_EQ(result.network->neurons, 16 * 18 + 15);
  }
}

TEST(CpuBackend, UnrefinedHypothesisIsExactOnNoiseFreeData) {
  NeuroPnPOptions options;
  options.refine_with_epnp = false;
  const auto instance = SatelliteInstance(0.2, 0.0, 23);
  const backends::SolveResult result = CpuBackend(options).Solve(instance.problem, 1).value();
  EXPECT_FALSE(result.refined);
  EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, instance.truth.R), 1e-4);
}

TEST(CpuBackend, SameSeedSameResult) {
  const auto instance = SatelliteInstance(0.3, 1.0, 24);
  NeuroPnPOptions options = FastOptions();
  const CpuBackend backend(options);
  const auto a = backend.Solve(instance.problem, 5).value();
  const auto b = backend.Solve(instance.problem, 5).value();
  EXPECT_EQ(a.pose.R, b.pose.R);
  EXPECT_EQ(a.pose.t, b.pose.t);
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.network->work, b.network->work);
}

TEST(BeyondPaper, HaltingSavesStepsAndKeepsTheAnswer) {
  const auto instance = SatelliteInstance(0.3, 0.0, 25);
  NeuroPnPOptions halting;
  halting.halt_on_convergence = true;
  const auto paper = CpuBackend(NeuroPnPOptions{}).Solve(instance.problem, 2).value();
  const auto fast = CpuBackend(halting).Solve(instance.problem, 2).value();
  EXPECT_LT(fast.network->gradient_steps, paper.network->gradient_steps / 2);
  EXPECT_EQ(fast.inliers, paper.inliers);
  EXPECT_LT(geometry::RotationErrorDeg(fast.pose.R, instance.truth.R), 1e-5);
}

TEST(BeyondPaper, SpectralStepSizeStaysInsideTheStabilityBound) {
  const auto instance = SatelliteInstance(0.3, 1.0, 30);
  NeuroPnPOptions options;
  options.scale_step_to_spectrum = true;
  const NeuroPnPNetwork network = BuildNetwork(instance.problem, options).value();
  CpuExecutor executor(network);
  for (int k = 0; k < 50; ++k) {
    const Matrix12d Q = SumGatedBlocks(network, executor.Sample());
    Eigen::SelfAdjointEigenSolver<Matrix12d> eigen(Q);
    const double alpha = StepSize(options, Q);
    // alpha (q_max + 2 lambda) < 2 with 2 lambda ~ 1 at equilibrium.
    EXPECT_LT(alpha * (eigen.eigenvalues()(11) + 1.0), 1.0 + 1e-12) << k;
    EXPECT_GT(alpha, 0.0);
  }
  options.scale_step_to_spectrum = false;
  EXPECT_EQ(StepSize(options, Matrix12d::Identity()), options.alpha);
}

// Used alone with the algebraic rule at a tight threshold, the scaled step's hypotheses halt
// less precisely (measured: 11 of 13 noise-free inliers at 2 px); inside the fast configuration,
// local optimization refits them, which is how it is meant to be used.
TEST(BeyondPaper, SpectralStepSizeInTheFastConfigurationIsExactWithFewerSteps) {
  const auto instance = SatelliteInstance(0.3, 0.0, 25);
  NeuroPnPOptions fixed_step = FastOptions();
  fixed_step.scale_step_to_spectrum = false;
  const auto a = CpuBackend(fixed_step).Solve(instance.problem, 2).value();
  const auto b = CpuBackend(FastOptions()).Solve(instance.problem, 2).value();
  std::vector<int> truth;
  for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
    if (!instance.is_outlier[i]) truth.push_back(static_cast<int>(i));
  }
  EXPECT_EQ(a.inliers, truth);
  EXPECT_EQ(b.inliers, truth);
  EXPECT_LT(b.network->gradient_steps, a.network->gradient_steps);
  EXPECT_LT(geometry::RotationErrorDeg(b.pose.R, instance.truth.R), 1e-5);
}

TEST(BeyondPaper, AdaptiveStoppingEndsEarlyWithoutOutliers) {
  const auto instance = SatelliteInstance(0.0, 0.5, 26);
  NeuroPnPOptions adaptive;
  adaptive.adaptive_hypotheses = true;
  adaptive.halt_on_convergence = true;
  const auto result = CpuBackend(adaptive).Solve(instance.problem, 3).value();
  EXPECT_LT(result.hypotheses, 20);
  EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, instance.truth.R), 0.5);
}

TEST(BeyondPaper, RequiredHypotheses) {
  EXPECT_EQ(RequiredHypotheses(6, 6, 1.0, 0.99), 1);
  // More outliers or higher confidence never need fewer hypotheses.
  EXPECT_LE(RequiredHypotheses(25, 25, 0.24, 0.99), RequiredHypotheses(25, 20, 0.24, 0.99));
  EXPECT_LE(RequiredHypotheses(25, 20, 0.24, 0.9), RequiredHypotheses(25, 20, 0.24, 0.99));
  // Too few inliers to ever draw 6 of them.
  EXPECT_EQ(RequiredHypotheses(25, 5, 0.24, 0.99), std::numeric_limits<int>::max());
  // A hypothesis with 4 inliers of 25 must not end the search (it once did, through
  // log(1 - 1e-20) = 0).
  EXPECT_EQ(RequiredHypotheses(25, 4, 0.24, 0.99), std::numeric_limits<int>::max());
  EXPECT_GT(RequiredHypotheses(25, 10, 0.24, 0.99), 1000);
}

TEST(BeyondPaper, ReprojectionVerificationIsAPixelThresholdOnTheCameraMatrix) {
  const auto instance = SatelliteInstance(0.3, 0.5, 27, /*threshold_px=*/3.0);
  NeuroPnPOptions options;
  options.verification = Verification::kReprojection;
  const NeuroPnPNetwork network = BuildNetwork(instance.problem, options).value();
  CpuExecutor executor(network);
  const PoseRequest request{AllInliers(instance), std::nullopt};
  const Vector12d p = executor.GeneratePoses({&request, 1}).front().p;
  for (const Vector12d& candidate : {Vector12d(p), Vector12d(-p)}) {
    // The division-free rule selects exactly the points the hypothesis' own camera matrix
    // reprojects within 3 px.
    std::vector<int> within;
    const double sign = geometry::CheiralSign(candidate, network.data.object);
    for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
      const double error_px = network.data.pixels_per_unit *
                              std::sqrt(geometry::SquaredReprojectionResidual(
                                  network.data.image[i], network.data.object[i], sign * candidate));
      if (error_px <= 3.0) within.push_back(static_cast<int>(i));
    }
    EXPECT_EQ(executor.Verify(candidate).inliers, within);
    for (int i : within) EXPECT_FALSE(instance.is_outlier[static_cast<size_t>(i)]);
    EXPECT_GE(within.size(), 11u);
  }
}

TEST(BadInput, NetworkRejectsCoplanarPointsAndBadOptions) {
  auto instance = SatelliteInstance(0.0, 0.0, 28);
  NeuroPnPOptions options;
  options.gradient_steps = 0;
  EXPECT_EQ(BuildNetwork(instance.problem, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  for (auto& X : instance.problem.points3d) X.z() = 0;
  const auto status = CpuBackend(NeuroPnPOptions{}).Solve(instance.problem, 0).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("coplanar"), std::string::npos);
}

TEST(BadInput, AllOutliersGivesNotFoundNotACrash) {
  auto instance = SatelliteInstance(0.0, 0.0, 29, /*threshold_px=*/0.001);
  std::mt19937_64 rng(3);
  for (auto& x : instance.problem.points2d) x += Eigen::Vector2d(rng() % 300, rng() % 300);
  NeuroPnPOptions options;
  options.inverse_iterations = 3;
  options.gradient_steps = 50;
  options.hypotheses = 10;
  options.verification = Verification::kReprojection;
  const auto result = CpuBackend(options).Solve(instance.problem, 0);
  if (!result.ok()) {
    EXPECT_EQ(result.status().code(), absl::StatusCode::kNotFound);
  }
}

}  // namespace
}  // namespace neuropose::neuropnp

namespace neuropose::backends::cpu {
namespace {

// A solve checks its stop condition between hypotheses: a passed deadline or a cancellation
// ends it with the matching status, after no more than the hypotheses already begun.
TEST(StopCondition, DeadlineAndCancellationEndASolveEarly) {
  const auto instance = neuropose::test_support::SatelliteInstance(0.3, 1.0, 4, 3.0);
  const CpuBackend backend(neuropnp::NeuroPnPOptions{});
  const absl::StatusOr<SolveResult> late = backend.SolveUntil(
      instance.problem, 1, neuropnp::StopCondition(absl::Now() - absl::Seconds(1), nullptr));
  EXPECT_EQ(late.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_NE(late.status().message().find("after 0 of"), std::string::npos) << late.status();
  const std::atomic<bool> cancelled{true};
  const absl::StatusOr<SolveResult> gone = backend.SolveUntil(
      instance.problem, 1, neuropnp::StopCondition(absl::InfiniteFuture(), &cancelled));
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kCancelled);
  EXPECT_TRUE(backend.SolveUntil(instance.problem, 1, {}).ok());
}

}  // namespace
}  // namespace neuropose::backends::cpu

namespace neuropose::neuropnp {
namespace {

// The paper's network stays what it was when v2 was added (2026-12-21): one solve, pinned to the
// digits the code gave then, with and without halting.
TEST(PaperNetwork, PinnedSolveIsUnchanged) {
  const auto instance = SatelliteInstance(0.3, 1.0, 7);
  for (bool halting : {false, true}) {
    NeuroPnPOptions options;
    options.halt_on_convergence = halting;
    options.hypotheses = 20;
    const backends::SolveResult result = CpuBackend{options}.Solve(instance.problem, 7).value();
    EXPECT_EQ(result.inliers, (std::vector<int>{0, 1, 3, 4, 5, 9, 12})) << halting;
    EXPECT_NEAR(result.pose.R(0, 0), -0.0094813020987207508, 1e-12) << halting;
    EXPECT_NEAR(result.pose.t(0), -709.28916198198817, 1e-8) << halting;
    EXPECT_NEAR(result.pose.t(1), 562.61743707493099, 1e-8) << halting;
    EXPECT_NEAR(result.pose.t(2), 8922.868887417304, 1e-7) << halting;
  }
}

}  // namespace
}  // namespace neuropose::neuropnp
