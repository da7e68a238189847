// The v2 network (neuropnp/options.h): its k-winners-take-all sampler, the heavy-ball weights'
// rates, both cpu steppings, exact poses on noise-free data, and a returned inlier set that the
// returned pose explains.
#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <string>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "backends/cpu/cpu_backend.h"
#include "backends/cpu/cpu_executor.h"
#include "eval/instances.h"
#include "geometry/camera.h"
#include "geometry/metrics.h"
#include "neuropnp/network.h"
#include "neuropnp/sampling.h"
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

int Open(const std::vector<uint8_t>& gates) {
  return static_cast<int>(std::count(gates.begin(), gates.end(), uint8_t{1}));
}

TEST(KWinnersSampler, DrawsExactlyMDistinctUniformly) {
  constexpr int kN = 10, kM = 6, kDraws = 30000;
  std::mt19937_64 rng(3);
  std::vector<int> hits(kN, 0);
  std::set<int> subsets;  // as bit masks
  for (int draw = 0; draw < kDraws; ++draw) {
    const std::vector<uint8_t> gates = SampleExactly(rng, kN, kM);
    ASSERT_EQ(gates.size(), size_t{kN});
    ASSERT_EQ(Open(gates), kM);
    int mask = 0;
    for (int i = 0; i < kN; ++i) {
      hits[static_cast<size_t>(i)] += gates[static_cast<size_t>(i)];
      mask |= gates[static_cast<size_t>(i)] << i;
    }
    subsets.insert(mask);
  }
  // Each index is drawn with probability m/N: binomial, 5 standard deviations.
  const double mean = kDraws * double{kM} / kN;
  const double sd = std::sqrt(kDraws * (double{kM} / kN) * (1 - double{kM} / kN));
  for (int i = 0; i < kN; ++i) EXPECT_NEAR(hits[static_cast<size_t>(i)], mean, 5 * sd) << i;
  // All C(10, 6) = 210 subsets occur (each with chance 1/210 per draw).
  EXPECT_EQ(subsets.size(), 210u);
}

std::string Gates(const std::vector<uint8_t>& gates) {
  std::string out;
  for (uint8_t g : gates) out += g ? '1' : '0';
  return out;
}

TEST(KWinnersSampler, TakesTheLargestKeysAndBreaksTiesToTheLowerIndex) {
  const std::vector<uint32_t> keys = {5, 9, 7, 9, 1, 7};
  EXPECT_EQ(Gates(KWinners(keys, 3)), "011100");
  EXPECT_EQ(Gates(KWinners(keys, 2)), "010100");
  EXPECT_EQ(Gates(KWinners(keys, 4)), "011101");
  EXPECT_EQ(Gates(KWinners(keys, 6)), "111111");
}

TEST(KWinnersSampler, CleanSampleProbabilityIsTheHypergeometricOne) {
  // C(13, 6) / C(18, 6) = 1716 / 18564.
  EXPECT_NEAR(CleanSampleProbability(18, 13, 6), 1716.0 / 18564.0, 1e-15);
  EXPECT_EQ(CleanSampleProbability(18, 5, 6), 0.0);
  EXPECT_EQ(CleanSampleProbability(12, 12, 6), 1.0);
  // log(0.01) / log(1 - 1716/18564) = 47.5.
  EXPECT_EQ(RequiredExactSampleHypotheses(18, 13, 6, 0.99), 48);
  EXPECT_EQ(RequiredExactSampleHypotheses(18, 18, 6, 0.99), 1);
}

TEST(KWinnersSampler, WeightedDrawsFollowThePrior) {
  // m = 1: one draw, in proportion to w; a zero weight never wins.
  const std::vector<double> weights = {1, 2, 3, 4, 0, 10};
  constexpr int kDraws = 40000;
  std::mt19937_64 rng(4);
  std::vector<int> hits(weights.size(), 0);
  for (int draw = 0; draw < kDraws; ++draw) {
    const std::vector<uint8_t> gates = SampleExactly(rng, 6, 1, weights);
    ASSERT_EQ(Open(gates), 1);
    for (size_t i = 0; i < gates.size(); ++i) hits[i] += gates[i];
  }
  EXPECT_EQ(hits[4], 0);
  for (size_t i = 0; i < weights.size(); ++i) {
    const double p = weights[i] / 20;
    EXPECT_NEAR(hits[i], kDraws * p, 5 * std::sqrt(kDraws * p * (1 - p)) + 1) << i;
  }
  // m = 6 of 8: exactly six distinct, the zero-weight ones never.
  const std::vector<double> eight = {1, 0, 1, 5, 1, 0, 2, 1};
  for (int draw = 0; draw < 1000; ++draw) {
    const std::vector<uint8_t> gates = SampleExactly(rng, 8, 6, eight);
    ASSERT_EQ(Open(gates), 6);
    ASSERT_EQ(gates[1] + gates[5], 0);
  }
}

TEST(KWinnersSampler, WeightedCleanSampleBoundHoldsAndIsExactForEqualWeights) {
  const std::vector<int> inliers = {0, 2, 3, 5, 6, 7, 9, 10, 11, 12};
  EXPECT_NEAR(CleanSampleLowerBound(std::vector<double>(14, 3.0), inliers, 6),
              CleanSampleProbability(14, 10, 6), 1e-14);
  std::vector<double> weights(14);
  for (size_t i = 0; i < weights.size(); ++i) weights[i] = 1 + static_cast<double>(i % 5);
  const double bound = CleanSampleLowerBound(weights, inliers, 6);
  std::mt19937_64 rng(6);
  constexpr int kDraws = 40000;
  int clean = 0;
  for (int draw = 0; draw < kDraws; ++draw) {
    const std::vector<uint8_t> gates = SampleExactly(rng, 14, 6, weights);
    bool ok = true;
    for (size_t i = 0; i < gates.size(); ++i) {
      if (gates[i] &&
          std::find(inliers.begin(), inliers.end(), static_cast<int>(i)) == inliers.end()) {
        ok = false;
      }
    }
    clean += ok ? 1 : 0;
  }
  const double p = static_cast<double>(clean) / kDraws;
  EXPECT_GT(bound, 0.0);
  EXPECT_LE(bound, p + 3 * std::sqrt(p * (1 - p) / kDraws)) << "measured " << p;
}

TEST(CpuBackendV2, APriorThatFavoursInliersNeedsFewerHypotheses) {
  const CpuBackend backend{V2Options()};
  int with_prior = 0, without = 0;
  for (uint64_t seed = 40; seed < 46; ++seed) {
    auto instance = SatelliteInstance(0.5, 1.0, seed, 4.0);
    // Without the prior a clean 6-sample of 9 inliers in 18 has chance 0.45%: the cap of 300
    // may end without one, and then there is no pose (NOT_FOUND) after all 300.
    const absl::StatusOr<backends::SolveResult> plain = backend.Solve(instance.problem, seed);
    if (!plain.ok()) {
      EXPECT_EQ(plain.status().code(), absl::StatusCode::kNotFound);
    }
    for (bool outlier : instance.is_outlier) instance.problem.weights.push_back(outlier ? 0.1 : 1);
    const backends::SolveResult guided = backend.Solve(instance.problem, seed).value();
    std::vector<int> truth;
    for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
      if (!instance.is_outlier[i]) truth.push_back(static_cast<int>(i));
    }
    EXPECT_EQ(guided.inliers, truth) << seed;
    with_prior += guided.hypotheses;
    without += plain.ok() ? plain->hypotheses : V2Options().hypotheses;
  }
  EXPECT_LT(with_prior * 4, without) << with_prior << " vs " << without;
}

// theta(t+1) = self theta(t) - step sigma theta(t) - momentum theta(t-1) for one eigenvalue.
std::vector<double> Trajectory(const HeavyBallWeights& w, double sigma, int steps) {
  std::vector<double> x = {1.0, 1.0};
  for (int t = 1; t < steps; ++t) {
    x.push_back(w.self * x[static_cast<size_t>(t)] - w.step * sigma * x[static_cast<size_t>(t)] -
                w.momentum * x[static_cast<size_t>(t - 1)]);
  }
  return x;
}

TEST(HeavyBallWeights, KeepTheNullDirectionAndDecayTheBandAtOneRate) {
  constexpr double kBound = 40;
  for (double gap : {1e-3, 1e-2, 0.3, 1.0}) {
    NeuroPnPOptions options = V2Options();
    options.momentum_gap = gap;
    Matrix12d Q = Matrix12d::Zero();
    Q(0, 0) = kBound;  // ||Q||_inf = 40
    const HeavyBallWeights w = V2Weights(options, Q);
    EXPECT_NEAR(w.self, 1 + w.momentum, 1e-15);
    const double rate = std::sqrt(w.momentum);  // (1 - g) / (2r), network.h
    const double r = (1 + std::sqrt(gap * (2 - gap))) / 2;
    EXPECT_NEAR(rate, (1 - gap) / (2 * r), 1e-12);
    EXPECT_NEAR(Trajectory(w, 0, 500).back(), 1.0, 1e-12) << "the null direction is kept";
    // Inside the band every direction decays at `rate` (complex roots); at its edges the root
    // is double, which adds a factor t. Measured over steps 200..400.
    for (double fraction : {gap, 0.5 * (1 + gap), gap + 0.9 * (1 - gap), 1.0}) {
      const std::vector<double> x = Trajectory(w, fraction * kBound, 401);
      double early = 0, late = 0;
      for (int t = 150; t <= 200; ++t) early = std::max(early, std::abs(x[static_cast<size_t>(t)]));
      for (int t = 350; t <= 400; ++t) late = std::max(late, std::abs(x[static_cast<size_t>(t)]));
      if (early < 1e-250) continue;  // already gone (g = 1: one step)
      const double measured = std::pow(late / early, 1.0 / 200);
      EXPECT_LT(measured, rate * 1.01) << gap << " " << fraction;
      EXPECT_GT(measured, rate * 0.97) << gap << " " << fraction;
    }
    // Below the band: real roots in (gamma, 1): no growth, no oscillation.
    for (double fraction : {0.1 * gap, 0.5 * gap}) {
      const std::vector<double> x = Trajectory(w, fraction * kBound, 2000);
      for (size_t t = 1; t < x.size(); ++t) {
        ASSERT_LE(x[t], x[t - 1] + 1e-15) << gap << " " << fraction << " " << t;
        ASSERT_GT(x[t], 0) << gap << " " << fraction << " " << t;
      }
    }
  }
}

TEST(CpuExecutorV2, FusedLanesStepTheSameNetworkAsNeuronByNeuron) {
  const auto instance = SatelliteInstance(0.3, 1.0, 13);
  for (bool halting : {false, true}) {
    NeuroPnPOptions options = V2Options();
    options.halt_on_convergence = halting;
    options.inverse_iterations = 8;  // some lanes halt, some run out
    const NeuroPnPNetwork network = BuildNetwork(instance.problem, options).value();
    CpuExecutor fused(network, Stepping::kFused);
    CpuExecutor reference(network, Stepping::kNeuronByNeuron);
    std::vector<PoseRequest> requests;
    for (int k = 0; k < 11; ++k) requests.push_back({fused.Sample(), std::nullopt});
    requests.push_back({requests[0].gates, reference.DefaultStart()});
    const auto a = fused.GeneratePoses(requests);
    const auto b = reference.GeneratePoses(requests);
    ASSERT_EQ(a.size(), b.size());
    for (size_t k = 0; k < a.size(); ++k) {
      EXPECT_EQ(a[k].gated, 6) << k;
      EXPECT_LT((a[k].p - b[k].p).norm(), 1e-9) << halting << " " << k;
      EXPECT_EQ(a[k].gradient_steps, b[k].gradient_steps) << k;
      EXPECT_EQ(a[k].inverse_iterations, b[k].inverse_iterations) << k;
      EXPECT_EQ(a[k].work, b[k].work) << k;
    }
  }
}

TEST(CpuExecutorV2, ConvergesToTheDltSolutionOfACleanSample) {
  const auto instance = SatelliteInstance(0.0, 1.0, 5);
  NeuroPnPOptions options = V2Options();
  const NeuroPnPNetwork network = BuildNetwork(instance.problem, options).value();
  CpuExecutor executor(network);
  std::vector<PoseRequest> requests;
  for (int k = 0; k < 16; ++k) requests.push_back({executor.Sample(), std::nullopt});
  const auto hypotheses = executor.GeneratePoses(requests);
  int converged = 0;
  for (size_t k = 0; k < hypotheses.size(); ++k) {
    Eigen::SelfAdjointEigenSolver<Matrix12d> eigen(SumGatedBlocks(network, requests[k].gates));
    const double cosine = std::abs(hypotheses[k].p.dot(eigen.eigenvectors().col(0)));
    EXPECT_NEAR(hypotheses[k].p.norm(), 1.0, 1e-12);
    // Well-conditioned samples (gap above the band's edge) converge to 1e-6.
    const Eigen::Matrix<double, 12, 1> sigma = eigen.eigenvalues();
    const double bound =
        SumGatedBlocks(network, requests[k].gates).cwiseAbs().rowwise().sum().maxCoeff();
    if (sigma(1) - sigma(0) > options.momentum_gap * bound) {
      EXPECT_GT(cosine, 1 - 1e-6) << k;
      EXPECT_LT(hypotheses[k].gradient_steps, int64_t{24} * 16) << k << ": halting ends it";
      ++converged;
    }
    EXPECT_LE(hypotheses[k].gradient_steps, int64_t{24} * 16);
  }
  // Six points of a satellite are often nearly degenerate; these seeds give 4 of 16 above g.
  EXPECT_GE(converged, 4);
}

TEST(CpuBackendV2, NoiseFreeDataGiveTheExactPoseAndInliers) {
  NeuroPnPOptions options = V2Options();
  for (bool refit : {true, false}) {
    options.refine_with_epnp = refit;
    // Without the EPnP refit the DLT's accuracy is the halting tolerance's.
    options.outer_tolerance = refit ? 1e-8 : 1e-15;
    const CpuBackend backend{options};
    for (uint64_t seed : {21, 22, 23}) {
      const auto instance = SatelliteInstance(0.3, 0.0, seed);
      const backends::SolveResult result = backend.Solve(instance.problem, seed).value();
      EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, instance.truth.R), refit ? 1e-6 : 1e-4)
          << seed;
      std::vector<int> truth;
      for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
        if (!instance.is_outlier[i]) truth.push_back(static_cast<int>(i));
      }
      EXPECT_EQ(result.inliers, truth) << seed;
    }
  }
}

TEST(CpuBackendV2, ReturnsTheInliersItsPoseExplains) {
  const CpuBackend backend{V2Options()};
  int solved = 0;
  for (uint64_t seed = 30; seed < 40; ++seed) {
    for (double eta : {0.2, 0.5}) {
      const auto instance = SatelliteInstance(eta, 3.0, seed, 9.0);
      const absl::StatusOr<backends::SolveResult> solve = backend.Solve(instance.problem, seed);
      if (!solve.ok()) {  // at 50% the cap may end without a clean sample: no pose
        EXPECT_EQ(solve.status().code(), absl::StatusCode::kNotFound) << seed << " " << eta;
        continue;
      }
      ++solved;
      const backends::SolveResult& result = *solve;
      const std::vector<double> errors =
          geometry::ReprojectionErrorsPx(instance.problem, result.pose);
      std::vector<int> explained;
      for (size_t i = 0; i < errors.size(); ++i) {
        if (errors[i] <= instance.problem.threshold_px) explained.push_back(static_cast<int>(i));
      }
      EXPECT_EQ(result.inliers, explained) << seed << " " << eta;
      EXPECT_GE(result.inliers.size(), 6u) << seed << " " << eta;
    }
  }
  EXPECT_GE(solved, 15);
}

// Noise with no pose in it: v2 answers NOT_FOUND rather than a pose that explains (almost)
// nothing.
TEST(CpuBackendV2, NoSupportedPoseIsNotFound) {
  const CpuBackend backend{V2Options()};
  int not_found = 0;
  for (uint64_t seed = 0; seed < 6; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> unit(-0.5, 0.5), u(0, 640), v(0, 480);
    geometry::PnPProblem problem;
    problem.camera.K << 800, 0, 320, 0, 800, 240, 0, 0, 1;
    problem.threshold_px = 1;
    for (int i = 0; i < 20; ++i) {
      problem.points3d.emplace_back(unit(rng), unit(rng), 4 + unit(rng));
      problem.points2d.emplace_back(u(rng), v(rng));
    }
    const absl::StatusOr<backends::SolveResult> result = backend.Solve(problem, seed);
    if (!result.ok()) {
      EXPECT_EQ(result.status().code(), absl::StatusCode::kNotFound) << result.status();
      ++not_found;
      continue;
    }
    EXPECT_GE(result->inliers.size(), 6u) << seed;
  }
  EXPECT_GT(not_found, 0);
}

// A robot's stream: 25 points of a 1 m object at about 4 m, f 800 px, 1 px noise, 3 px
// threshold; outliers either anywhere in the 640 x 480 image or, with far_outliers, 3D points up
// to 1000 m away (the outliers must rule neither the preconditioning nor the refit).
geometry::PnPProblem RobotFrame(std::mt19937_64& rng, bool far_outliers, geometry::Pose& truth) {
  std::uniform_real_distribution<double> unit(-0.5, 0.5), u(0, 640), v(0, 480), far(-1000, 1000);
  std::normal_distribution<double> noise(0, 1);
  geometry::PnPProblem problem;
  problem.camera.K << 800, 0, 320, 0, 800, 240, 0, 0, 1;
  problem.threshold_px = 3;
  truth = eval::RandomViewingPose(problem.camera, 640, 480, 0.87, rng);
  truth.t = Eigen::Vector3d(0.1 * unit(rng), 0.1 * unit(rng), 4.0);
  for (int i = 0; i < 25; ++i) problem.points3d.emplace_back(unit(rng), unit(rng), unit(rng));
  problem.points2d = geometry::ProjectToPixels(problem.camera, truth, problem.points3d);
  for (auto& x : problem.points2d) x += Eigen::Vector2d(noise(rng), noise(rng));
  for (int i = 0; i < 8; ++i) {  // 30%
    if (far_outliers) {
      problem.points3d[static_cast<size_t>(i)] = Eigen::Vector3d(far(rng), far(rng), far(rng));
    } else {
      problem.points2d[static_cast<size_t>(i)] = Eigen::Vector2d(u(rng), v(rng));
    }
  }
  return problem;
}

TEST(CpuBackendV2, ARobotLikeStreamLosesNoFrame) {
  const CpuBackend backend{V2Options()};
  for (bool far_outliers : {false, true}) {
    std::mt19937_64 rng(far_outliers ? 11 : 7);
    double sum = 0;
    for (int frame = 0; frame < 60; ++frame) {
      geometry::Pose truth;
      const geometry::PnPProblem problem = RobotFrame(rng, far_outliers, truth);
      const backends::SolveResult result = backend.Solve(problem, frame).value();
      const double error = geometry::RotationErrorDeg(result.pose.R, truth.R);
      EXPECT_LT(error, 5.0) << far_outliers << " frame " << frame;
      sum += error;
    }
    // 1 px noise on a 1 m object at 4 m: EPnP-RANSAC gives about 0.4 deg on this class.
    EXPECT_LT(sum / 60, 1.0) << far_outliers;
  }
}

// The pixel threshold with fx != fy: v2 verifies the true camera matrix exactly as the pixel
// rule does, whatever the aspect (the paper's one mean focal length admits too much in one axis
// and too little in the other).
TEST(CpuExecutorV2, VerificationIsThePixelRuleForAnisotropicFocalLengths) {
  for (double aspect : {1.0, 20.0, 0.05}) {
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> unit(-0.5, 0.5), jitter(-6, 6);
    geometry::PnPProblem problem;
    problem.camera.K << 800, 0, 320, 0, 800 * aspect, 240, 0, 0, 1;
    problem.threshold_px = 3;
    const geometry::Pose truth{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.05, -0.02, 4.0)};
    for (int i = 0; i < 40; ++i) problem.points3d.emplace_back(unit(rng), unit(rng), unit(rng));
    problem.points2d = geometry::ProjectToPixels(problem.camera, truth, problem.points3d);
    // Pixel errors up to 6 px in one axis: about half within the 3 px threshold.
    for (size_t i = 0; i < problem.points2d.size(); ++i) {
      problem.points2d[i][i % 2] += jitter(rng);
    }
    const NeuroPnPNetwork network = BuildNetwork(problem, V2Options()).value();
    // The true camera matrix in the network's preconditioned coordinates.
    Eigen::Matrix<double, 3, 4> Rt;
    Rt << truth.R, truth.t;
    const Eigen::Matrix<double, 3, 4> P = network.data.image_transform.AsMatrix() * Rt *
                                          network.data.object_transform.AsMatrix().inverse();
    Vector12d p = geometry::ToParameterVector(P);
    p *= network.options.norm / p.norm();
    CpuExecutor executor(network);
    const std::vector<double> errors = geometry::ReprojectionErrorsPx(problem, truth);
    std::vector<int> within;
    for (size_t i = 0; i < errors.size(); ++i) {
      if (errors[i] <= problem.threshold_px) within.push_back(static_cast<int>(i));
    }
    ASSERT_GT(within.size(), 5u);
    ASSERT_LT(within.size(), 35u);
    EXPECT_EQ(executor.Verify(p).inliers, within) << "fy / fx = " << aspect;
  }
}

TEST(BuildNetworkV2, RefusesSamplesAndWeightsItCannotRun) {
  const auto instance = SatelliteInstance(0.0, 1.0, 1);  // N = 18
  const auto refused = [&](auto edit, const std::string& field) {
    NeuroPnPOptions options = V2Options();
    edit(options);
    const absl::Status status = BuildNetwork(instance.problem, options).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_NE(status.message().find(field), std::string_view::npos) << status.message();
    EXPECT_EQ(status.message().find('\n'), std::string_view::npos) << status.message();
  };
  refused([](NeuroPnPOptions& o) { o.sample_size = 5; }, "sample size");
  refused([](NeuroPnPOptions& o) { o.sample_size = 19; }, "N = 18");
  refused([](NeuroPnPOptions& o) { o.momentum_gap = 0; }, "momentum gap");
  refused([](NeuroPnPOptions& o) { o.momentum_gap = 1.5; }, "momentum gap");
  refused([](NeuroPnPOptions& o) { o.refit_rounds = -1; }, "refit rounds");
  NeuroPnPOptions all = V2Options();
  all.sample_size = 18;
  EXPECT_TRUE(BuildNetwork(instance.problem, all).ok());
  // Weights: one per point, finite, >= 0, at least m positive.
  const auto weighted = [&](std::vector<double> weights, const std::string& field) {
    geometry::PnPProblem problem = instance.problem;
    problem.weights = std::move(weights);
    const absl::Status status = BuildNetwork(problem, V2Options()).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_NE(status.message().find(field), std::string_view::npos) << status.message();
  };
  weighted(std::vector<double>(17, 1.0), "weights has 17 entries for 18");
  std::vector<double> bad(18, 1.0);
  bad[3] = -1;
  weighted(bad, "weights[3]");
  bad[3] = std::nan("");
  weighted(bad, "weights[3]");
  std::vector<double> few(18, 0.0);
  for (int i = 0; i < 5; ++i) few[static_cast<size_t>(i)] = 1;
  weighted(few, "only 5 are positive");
  few[5] = 1;
  NeuroPnPOptions eight = V2Options();
  eight.sample_size = 8;
  geometry::PnPProblem six_positive = instance.problem;
  six_positive.weights = few;
  EXPECT_NE(BuildNetwork(six_positive, eight).status().message().find("for samples of m = 8"),
            std::string_view::npos);
}

TEST(TopologyV2, CountsTheKWinnersSynapsesAndNoLambdaLoop) {
  for (SynapseLayout layout : {SynapseLayout::kPaperDense, SynapseLayout::kFactored}) {
    const Topology paper(20, layout, Verification::kReprojection, NetworkVersion::kPaper);
    const Topology v2(20, layout, Verification::kReprojection, NetworkVersion::kV2);
    EXPECT_EQ(paper.neurons(), v2.neurons());
    // theta -> lambda (12) and lambda -> theta (12) are the paper's, not v2's.
    EXPECT_EQ(paper.gradient_step_always().synapses - v2.gradient_step_always().synapses, 24);
    EXPECT_EQ(paper.gradient_step_per_gate().synapses, v2.gradient_step_per_gate().synapses);
    int to_chi = 0;
    for (int z = 0; z < 20; ++z) {
      v2.ForEachTarget(
          z, [&](int target, bool) { to_chi += target == v2.group(GroupId::kChi).begin ? 1 : 0; });
    }
    EXPECT_EQ(to_chi, 20);
    const cost::WorkCounts sampling = SamplingWork(v2, 6);
    EXPECT_EQ(sampling.time_steps, kSampleKeyBits + 1);
    EXPECT_EQ(GradientStepWork(paper, 6).spikes - GradientStepWork(v2, 6).spikes, 1);
  }
}

}  // namespace
}  // namespace neuropose::neuropnp
