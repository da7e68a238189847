// The classical peers (opencv-epnp, -lm, -p3p, -usac, opengv): exact on noise-free data with
// outliers, one seed one answer, and the same refusals as every backend.
#include <gtest/gtest.h>

#include "backends/registry.h"
#include "geometry/metrics.h"
#include "tests/test_scenes.h"

namespace neuropose::backends {
namespace {

class ClassicalBackendTest : public ::testing::TestWithParam<std::string> {
 protected:
  std::unique_ptr<PoseBackend> Make() const { return MakeBackend(GetParam(), {}).value(); }
};

TEST_P(ClassicalBackendTest, NoiseFreeDataWithOutliersGiveThePoseAndTheInliers) {
  const std::unique_ptr<PoseBackend> backend = Make();
  EXPECT_EQ(backend->name(), GetParam());
  for (uint64_t seed : {21, 22, 23}) {
    const auto instance = test_support::SatelliteInstance(0.3, 0.0, seed);
    const SolveResult result = backend->Solve(instance.problem, seed).value();
    EXPECT_LT(geometry::RotationErrorDeg(result.pose.R, instance.truth.R), 1e-5) << seed;
    EXPECT_LT(geometry::RelativeTranslationError(result.pose.t, instance.truth.t), 1e-6) << seed;
    std::vector<int> truth;
    for (size_t i = 0; i < instance.is_outlier.size(); ++i) {
      if (!instance.is_outlier[i]) truth.push_back(static_cast<int>(i));
    }
    EXPECT_EQ(result.inliers, truth) << seed;
  }
}

TEST_P(ClassicalBackendTest, OneSeedOneAnswer) {
  const std::unique_ptr<PoseBackend> backend = Make();
  const auto instance = test_support::SatelliteInstance(0.4, 2.0, 9, 6.0);
  const SolveResult a = backend->Solve(instance.problem, 5).value();
  const SolveResult b = backend->Solve(instance.problem, 5).value();
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.pose.R, b.pose.R);
  EXPECT_EQ(a.pose.t, b.pose.t);
}

TEST_P(ClassicalBackendTest, RefusesAProblemTooSmallToSolve) {
  auto instance = test_support::SatelliteInstance(0.0, 0.0, 1);
  instance.problem.points2d.resize(5);
  instance.problem.points3d.resize(5);
  const absl::Status status = Make()->Solve(instance.problem, 1).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
}

INSTANTIATE_TEST_SUITE_P(Peers, ClassicalBackendTest,
                         ::testing::Values("opencv-epnp", "opencv-lm", "opencv-p3p", "opencv-usac",
                                           "opengv"),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           std::string name = param.param;
                           std::erase(name, '-');
                           return name;
                         });

}  // namespace
}  // namespace neuropose::backends
