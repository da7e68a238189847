// The pose covariance (geometry/pose_covariance.h): its convention, its Jacobian (distortion
// included) against finite differences, and its calibration: over many noisy problems the
// squared Mahalanobis error of a maximum-likelihood pose must cover like chi-square(6).
#include "geometry/pose_covariance.h"

#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "backends/registry.h"
#include "geometry/camera.h"

namespace neuropose::geometry {
namespace {

Eigen::Matrix3d Exp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  return angle == 0 ? Eigen::Matrix3d::Identity()
                    : Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

struct Scene {
  PnPProblem problem;
  Pose truth;
};

// n points in a 0.2 m box 0.8 m ahead, seen by a 600 px camera, with pixel noise `sigma`.
Scene NoisyScene(std::mt19937_64& rng, int n, double sigma, std::vector<double> distortion = {}) {
  std::uniform_real_distribution<double> box(-0.1, 0.1), turn(-0.6, 0.6);
  std::normal_distribution<double> noise(0, sigma);
  Scene s;
  s.problem.camera.K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  s.problem.camera.distortion = std::move(distortion);
  s.truth.R = Exp({turn(rng), turn(rng), turn(rng)});
  s.truth.t = {box(rng), box(rng), 0.8};
  for (int i = 0; i < n; ++i) s.problem.points3d.emplace_back(box(rng), box(rng), box(rng));
  s.problem.points2d = ProjectToPixels(s.problem.camera, s.truth, s.problem.points3d);
  for (Eigen::Vector2d& x : s.problem.points2d) x += Eigen::Vector2d(noise(rng), noise(rng));
  s.problem.threshold_px = 4 * std::max(sigma, 0.25);
  return s;
}

std::vector<int> All(int n) {
  std::vector<int> indices(n);
  for (int i = 0; i < n; ++i) indices[i] = i;
  return indices;
}

TEST(PoseCovariance, ErrorIsALeftRotationVectorAndATranslationDifference) {
  Pose estimate;
  estimate.R = Exp({0.3, -0.2, 0.1});
  estimate.t = {0.1, 0.2, 1.0};
  const Eigen::Vector3d delta(0.01, -0.02, 0.015), tau(0.003, -0.001, 0.002);
  Pose truth;
  truth.R = Exp(delta) * estimate.R;
  truth.t = estimate.t + tau;
  const Vector6d e = PoseError(truth, estimate);
  EXPECT_LT((e.head<3>() - delta).norm(), 1e-12);
  EXPECT_LT((e.tail<3>() - tau).norm(), 1e-12);
}

// σ²(JᵀJ)⁻¹ with J by central differences of the projection (distortion included), in the
// same convention, against the analytic one.
TEST(PoseCovariance, MatchesFiniteDifferencesWithDistortion) {
  std::mt19937_64 rng(3);
  const Scene s = NoisyScene(rng, 20, 1.0, {-0.2, 0.05, 0.001, -0.002, 0.01});
  const std::vector<int> inliers = All(20);
  const absl::StatusOr<PoseUncertainty> u = EstimatePoseUncertainty(s.problem, s.truth, inliers);
  ASSERT_TRUE(u.ok()) << u.status();
  Eigen::Matrix<double, 40, 6> J;
  const double h = 1e-6;
  for (int c = 0; c < 6; ++c) {
    Vector6d step = Vector6d::Zero();
    step(c) = h;
    auto perturbed = [&](double sign) {
      Pose p;
      p.R = Exp(sign * step.head<3>()) * s.truth.R;
      p.t = s.truth.t + sign * step.tail<3>();
      return ProjectToPixels(s.problem.camera, p, s.problem.points3d);
    };
    const auto plus = perturbed(1), minus = perturbed(-1);
    for (int i = 0; i < 20; ++i) J.block<2, 1>(2 * i, c) = (plus[i] - minus[i]) / (2 * h);
  }
  const Matrix6d expected = EstimatedNoiseInflation(2 * 20 - 6) * u->sigma_px * u->sigma_px *
                            (J.transpose() * J).inverse();
  EXPECT_LT((u->covariance - expected).norm(), 1e-4 * expected.norm());
  EXPECT_GT(u->confidence, 0.5);
  EXPECT_LE(u->confidence, 1.0);
}

// Reference values: F(6, ν) 95% quantiles from standard tables (2.6613 at ν 18, 2.4453 at
// 28), and χ²(6)/6 in the limit.
TEST(PoseCovariance, FQuantilesMatchTables) {
  EXPECT_NEAR(FQuantile(0.95, 6, 18), 2.6613, 1e-3);
  EXPECT_NEAR(FQuantile(0.95, 6, 28), 2.4453, 1e-3);
  EXPECT_NEAR(FQuantile(0.95, 6, 100000), kChiSquare6Bound95 / 6, 1e-3);
  EXPECT_NEAR(FQuantile(0.5, 2, 2), 1.0, 1e-9);  // F(2, 2) is symmetric in log around 1
  EXPECT_NEAR(EstimatedNoiseInflation(100000), 1.0, 1e-3);
}

TEST(PoseCovariance, RefusesTooFewInliers) {
  std::mt19937_64 rng(4);
  const Scene s = NoisyScene(rng, 10, 1.0);
  EXPECT_EQ(EstimatePoseUncertainty(s.problem, s.truth, {0, 1, 2}).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

// The calibration claim: the maximum-likelihood pose (OpenCV's LM refit on every point; no
// outliers) has eᵀΣ⁻¹e ≤ the χ²(6) 95% bound for about 95% of 400 problems at σ = 1 px (the
// issue's band is 90-98%; a fixed seed makes the figure repeatable).
TEST(PoseCovariance, CoversLikeChiSquareSixForMaximumLikelihoodPoses) {
  auto lm = *backends::MakeBackend("opencv-lm", {.refine_with_epnp = false});
  std::mt19937_64 rng(5);
  int covered = 0, counted = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Scene s = NoisyScene(rng, 25, 1.0);
    const auto result = lm->Solve(s.problem, trial);
    ASSERT_TRUE(result.ok()) << result.status();
    ASSERT_TRUE(result->uncertainty.has_value());
    ++counted;
    covered += SquaredMahalanobis(PoseError(s.truth, result->pose),
                                  result->uncertainty->covariance) <= kChiSquare6Bound95;
  }
  const double coverage = static_cast<double>(covered) / counted;
  EXPECT_GE(coverage, 0.90);
  EXPECT_LE(coverage, 0.98);
}

}  // namespace
}  // namespace neuropose::geometry
