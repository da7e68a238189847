// The two stages of events to pose apart (pipeline/stack_pose.h): the landmark problem between
// them and the inliers mapped back to the model's landmarks, as the daemon runs them.
#include "pipeline/stack_pose.h"

#include <gtest/gtest.h>

namespace neuropose::pipeline {
namespace {

PoseModel FiveLandmarkModel() {
  PoseModel model;
  for (int i = 0; i < 5; ++i) model.points3d.emplace_back(i, 2 * i, 3 * i);
  return model;
}

std::vector<spose::DecodedLandmark> Landmarks(const std::vector<double>& confidences) {
  std::vector<spose::DecodedLandmark> out;
  for (size_t i = 0; i < confidences.size(); ++i) {
    out.push_back(
        {.point = Eigen::Vector2d(10.0 * static_cast<double>(i), 1), .confidence = confidences[i]});
  }
  return out;
}

TEST(StackPoseTest, StackProblemKeepsTheConfidentLandmarksAndNamesTheStack) {
  StackPoseOptions options;
  options.min_confidence = 0.5;
  options.threshold_px = 3;
  const absl::StatusOr<LandmarkProblem> problem =
      StackProblem(FiveLandmarkModel(), Landmarks({0.9, 0.1, 0.8, 0.7, 0.6}), options, 42);
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_EQ(problem->used, (std::vector<int>{0, 2, 3, 4}));
  EXPECT_EQ(problem->problem.id, "stack 42");
  EXPECT_EQ(problem->problem.threshold_px, 3);
  ASSERT_EQ(problem->problem.points3d.size(), 4u);
  EXPECT_EQ(problem->problem.points3d[1], Eigen::Vector3d(2, 4, 6));
  EXPECT_EQ(problem->problem.points2d[1], Eigen::Vector2d(20, 1));
  // The confidences ride along as the sampler's prior, unless told not to.
  EXPECT_EQ(problem->problem.weights, (std::vector<double>{0.9, 0.8, 0.7, 0.6}));
  options.confidence_as_prior = false;
  EXPECT_TRUE(StackProblem(FiveLandmarkModel(), Landmarks({0.9, 0.1, 0.8, 0.7, 0.6}), options, 42)
                  ->problem.weights.empty());
  // Fewer than 4 confident landmarks: no problem.
  EXPECT_EQ(StackProblem(FiveLandmarkModel(), Landmarks({0.9, 0.1, 0.1, 0.7, 0.6}), options, 1)
                .status()
                .code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(StackPoseTest, InliersAreMappedToTheModelsLandmarks) {
  std::vector<int> inliers = {0, 2, 3};
  InliersToLandmarks({0, 2, 3, 4}, inliers);
  EXPECT_EQ(inliers, (std::vector<int>{0, 3, 4}));
  std::vector<int> beyond = {7};  // no solve returns one; kept rather than read past `used`
  InliersToLandmarks({0, 2}, beyond);
  EXPECT_EQ(beyond, (std::vector<int>{7}));
}

}  // namespace
}  // namespace neuropose::pipeline
