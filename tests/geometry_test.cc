#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "geometry/camera.h"
#include "geometry/dlt.h"
#include "geometry/epnp_refinement.h"
#include "geometry/metrics.h"
#include "geometry/normalization.h"
#include "geometry/pose_recovery.h"
#include "geometry/problem_validation.h"
#include "tests/test_scenes.h"

namespace neuropose::geometry {
namespace {

using test_support::SatelliteInstance;

// The true p in preconditioned coordinates: P_hat ~ T2 [R | t] T3^-1.
Vector12d TrueParameters(const PnPProblem& problem, const Pose& truth,
                         const NormalizedCorrespondences& data) {
  Matrix34d Rt;
  Rt << truth.R, truth.t;
  const Matrix34d P =
      data.image_transform.AsMatrix() * Rt * data.object_transform.AsMatrix().inverse();
  (void)problem;
  return ToParameterVector(P).normalized();
}

TEST(Dlt, ExactCorrespondencesAreInTheNullSpace) {
  const auto instance = SatelliteInstance(0.0, 0.0, 3);
  const auto data = NormalizeCorrespondences(instance.problem).value();
  const Vector12d p = TrueParameters(instance.problem, instance.truth, data);
  for (size_t i = 0; i < data.image.size(); ++i) {
    EXPECT_LT((DltRows(data.image[i], data.object[i]) * p).norm(), 1e-12);
    EXPECT_LT(std::abs(DltThirdRow(data.image[i], data.object[i]) * p), 1e-12);
    EXPECT_LT(AlgebraicResidual(data.image[i], data.object[i], p), 1e-24);
  }
}

TEST(Dlt, GatedBlockIsTheSumOverAllThreeRows) {
  const Eigen::Vector2d x(0.3, -1.2);
  const Eigen::Vector3d X(0.5, -0.7, 1.9);
  const DltRowPair A = DltRows(x, X);
  const DltRow third = DltThirdRow(x, X);
  const Matrix12d three_rows = A.transpose() * A + third.transpose() * third;
  EXPECT_LT((GatedBlock(x, X) - three_rows).cwiseAbs().maxCoeff(), 1e-14);
  // The two-row A^T A of the paper's A_i lacks the third row's term, so they differ.
  EXPECT_GT((GatedBlock(x, X) - A.transpose() * A).cwiseAbs().maxCoeff(), 0.1);
}

TEST(Dlt, GatedSumHasTheTrueParametersAsItsNullVector) {
  const auto instance = SatelliteInstance(0.0, 0.0, 4);
  const auto data = NormalizeCorrespondences(instance.problem).value();
  Matrix12d Q = Matrix12d::Zero();
  for (size_t i = 0; i < data.image.size(); ++i) Q += GatedBlock(data.image[i], data.object[i]);
  Eigen::SelfAdjointEigenSolver<Matrix12d> eigen(Q);
  const Vector12d p = TrueParameters(instance.problem, instance.truth, data);
  EXPECT_LT(eigen.eigenvalues()(0), 1e-10);
  EXPECT_GT(std::abs(eigen.eigenvectors().col(0).dot(p)), 1 - 1e-10);
  // Preconditioning makes the rest of the spectrum O(1), which the dynamics need.
  EXPECT_GT(eigen.eigenvalues()(1), 1e-2);
  EXPECT_LT(eigen.eigenvalues()(11), 400);
}

TEST(Normalization, IsotropicMeanDistances) {
  const auto instance = SatelliteInstance(0.0, 0.0, 5);
  const auto data = NormalizeCorrespondences(instance.problem).value();
  Eigen::Vector2d c2 = Eigen::Vector2d::Zero();
  Eigen::Vector3d c3 = Eigen::Vector3d::Zero();
  double d2 = 0, d3 = 0;
  for (size_t i = 0; i < data.image.size(); ++i) {
    c2 += data.image[i];
    c3 += data.object[i];
    d2 += data.image[i].norm();
    d3 += data.object[i].norm();
  }
  const double n = static_cast<double>(data.image.size());
  EXPECT_LT(c2.norm() / n, 1e-12);
  EXPECT_LT(c3.norm() / n, 1e-12);
  EXPECT_NEAR(d2 / n, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(d3 / n, std::sqrt(3.0), 1e-12);
}

TEST(PoseRecovery, UndoesPreconditioningScaleAndSign) {
  const auto instance = SatelliteInstance(0.0, 0.0, 6);
  const auto data = NormalizeCorrespondences(instance.problem).value();
  const Vector12d p = TrueParameters(instance.problem, instance.truth, data);
  for (double factor : {1.0, -3.5, 0.01}) {
    const Pose pose = RecoverPose(factor * p, data).value();
    EXPECT_LT(RotationErrorDeg(pose.R, instance.truth.R), 1e-6) << factor;
    EXPECT_LT(RelativeTranslationError(pose.t, instance.truth.t), 1e-9) << factor;
    EXPECT_NEAR(pose.R.determinant(), 1.0, 1e-12);
  }
  EXPECT_FALSE(RecoverPose(Vector12d::Zero(), data).ok());
  Vector12d bad = p;
  bad(3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(RecoverPose(bad, data).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Camera, DistortionRoundTrip) {
  CameraIntrinsics camera;
  camera.K << 292.52, 0, 172.61, 0, 293.19, 130.125, 0, 0, 1;
  camera.distortion = {-0.362, 0.115, 0.00096, 4.6e-6, 0.130};  // E-POSE's DAVIS346
  Pose pose;
  pose.t = Eigen::Vector3d(0.01, -0.02, 0.6);
  const std::vector<Eigen::Vector3d> points = {{0.05, 0.03, 0.0}, {-0.04, 0.02, 0.05}, {0, 0, 0}};
  const auto pixels = ProjectToPixels(camera, pose, points);
  const auto rays = PixelsToNormalized(camera, pixels);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d Xc = pose.R * points[i] + pose.t;
    EXPECT_LT((rays[i] - Xc.hnormalized()).norm(), 1e-6);
  }
}

TEST(Metrics, RotationAndTranslationErrors) {
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  EXPECT_NEAR(RotationErrorDeg(R, Eigen::Matrix3d::Identity()), 30.0, 1e-9);
  EXPECT_NEAR(RotationErrorDeg(R, R), 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(TranslationError({1, 2, 2}, {0, 0, 0}), 3.0);
  EXPECT_DOUBLE_EQ(RelativeTranslationError({0, 0, 11}, {0, 0, 10}), 0.1);
}

TEST(Metrics, InlierOutlierAuc) {
  const std::vector<bool> labels = {false, false, true, true};
  EXPECT_DOUBLE_EQ(InlierOutlierAuc({0.1, 0.2, 5, 9}, labels), 1.0);
  EXPECT_DOUBLE_EQ(InlierOutlierAuc({5, 9, 0.1, 0.2}, labels), 0.0);
  EXPECT_DOUBLE_EQ(InlierOutlierAuc({1, 1, 1, 1}, labels), 0.5);
  EXPECT_DOUBLE_EQ(InlierOutlierAuc({0.1, 3, 2, 9}, labels), 0.75);
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_DOUBLE_EQ(InlierOutlierAuc({0.1, 0.2, inf, inf}, labels), 1.0);
  EXPECT_DOUBLE_EQ(InlierOutlierAuc({0.1, 0.2}, {false, false}), 1.0);
}

TEST(EpnpRefinement, ExactOnNoiseFreeInliers) {
  const auto instance = SatelliteInstance(0.3, 0.0, 8);
  std::vector<int> inliers;
  for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
    if (!instance.is_outlier[i]) inliers.push_back(static_cast<int>(i));
  }
  const Pose pose = RefineWithEpnp(instance.problem, inliers).value();
  EXPECT_LT(RotationErrorDeg(pose.R, instance.truth.R), 1e-6);
  EXPECT_EQ(RefineWithEpnp(instance.problem, {0, 1, 2}).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

// Each kind of bad input gets INVALID_ARGUMENT with a message that names it.
struct BadInputCase {
  const char* name;
  void (*spoil)(PnPProblem&);
  const char* message_part;
};

class ValidationTest : public ::testing::TestWithParam<BadInputCase> {};

TEST_P(ValidationTest, RejectsWithAClearMessage) {
  PnPProblem problem = SatelliteInstance(0.0, 0.0, 9).problem;
  ASSERT_TRUE(ValidateProblem(problem).ok());
  GetParam().spoil(problem);
  const absl::Status status = ValidateProblem(problem);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(GetParam().message_part), std::string::npos) << status;
}

const double kNaN = std::numeric_limits<double>::quiet_NaN();

INSTANTIATE_TEST_SUITE_P(
    BadInput, ValidationTest,
    ::testing::Values(
        BadInputCase{"TooFew", [](PnPProblem& p) { p.points2d.resize(5), p.points3d.resize(5); },
                     "at least 6"},
        BadInputCase{"MismatchedLengths", [](PnPProblem& p) { p.points3d.pop_back(); },
                     "entries but points3d has"},
        BadInputCase{"NaN2d", [](PnPProblem& p) { p.points2d[2].x() = kNaN; }, "points2d[2]"},
        BadInputCase{
            "Inf3d",
            [](PnPProblem& p) { p.points3d[4].z() = std::numeric_limits<double>::infinity(); },
            "points3d[4]"},
        BadInputCase{"SingularK", [](PnPProblem& p) { p.camera.K(0, 0) = 0; }, "singular"},
        BadInputCase{"NonFiniteK", [](PnPProblem& p) { p.camera.K(0, 2) = kNaN; }, "K is not"},
        BadInputCase{"BadKRow", [](PnPProblem& p) { p.camera.K(2, 0) = 1; }, "upper triangular"},
        BadInputCase{"Threshold", [](PnPProblem& p) { p.threshold_px = -1; }, "threshold"},
        BadInputCase{"DistortionLength",
                     [](PnPProblem& p) {
                       p.camera.distortion = {0.1, 0.2};
                     },
                     "distortion"},
        BadInputCase{"Collinear",
                     [](PnPProblem& p) {
                       for (size_t i = 0; i < p.points3d.size(); ++i) {
                         p.points3d[i] = Eigen::Vector3d(1, 2, 3) * static_cast<double>(i);
                       }
                     },
                     "collinear"},
        BadInputCase{"Coincident2d",
                     [](PnPProblem& p) {
                       for (auto& x : p.points2d) x = p.points2d[0];
                     },
                     "points2d all coincide"},
        BadInputCase{"Huge2d", [](PnPProblem& p) { p.points2d[3].x() = 1e200; }, "points2d[3] is"},
        BadInputCase{"Huge3d", [](PnPProblem& p) { p.points3d[1].y() = -1e200; }, "points3d[1] is"},
        BadInputCase{"HugeK", [](PnPProblem& p) { p.camera.K(0, 0) = 1e300; }, "K has an entry"},
        BadInputCase{"HugeDistortion",
                     [](PnPProblem& p) {
                       p.camera.distortion = {1e10, 0, 0, 0, 0};
                     },
                     "not a calibration"}),
    [](const ::testing::TestParamInfo<BadInputCase>& param) {
      return std::string(param.param.name);
    });

// One far point (an outlier at 10^9) must not make the other points look collinear, nor set
// the preconditioning's centroid and scale alone.
TEST(Validation, AGrossOutlierDoesNotDecideDegeneracyOrScale) {
  PnPProblem problem = SatelliteInstance(0.0, 0.0, 9).problem;
  const Similarity3d clean = FitIsotropic<3>(problem.points3d);
  problem.points3d[0] = Eigen::Vector3d(1e9, 0, 0);
  EXPECT_TRUE(ValidateProblem(problem).ok()) << ValidateProblem(problem);
  const Similarity3d with_outlier = FitIsotropic<3>(problem.points3d);
  EXPECT_GT(with_outlier.scale, 0.5 * clean.scale);
  EXPECT_LT(with_outlier.scale, 2.0 * clean.scale);
  // Without gross outliers the fit is Hartley's, exactly.
  PnPProblem plain = SatelliteInstance(0.0, 0.0, 9).problem;
  EXPECT_EQ(WithoutGrossOutliers<3>(plain.points3d).size(), plain.points3d.size());
}

TEST(Validation, CoplanarPointsAreRejectedForTheDlt) {
  PnPProblem problem = SatelliteInstance(0.0, 0.0, 10).problem;
  EXPECT_TRUE(ValidateNonCoplanar(problem.points3d).ok());
  for (auto& X : problem.points3d) X.z() = 0.5 * X.x() - 2 * X.y() + 7;
  const absl::Status status = ValidateNonCoplanar(problem.points3d);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("coplanar"), std::string::npos);
}

}  // namespace
}  // namespace neuropose::geometry
