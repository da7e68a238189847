// Tracking (tracking/, PoseBackend::SolveFromGuess): the motion model predicts smooth motion,
// coasts and gives up as documented, every backend starts from a good guess and re-acquires
// from a bad one, and tracked sequences survive dropped frames, outlier bursts and occlusion.
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "backends/registry.h"
#include "backends/tracked_solve.h"
#include "eval/tracking_sequence.h"
#include "geometry/metrics.h"
#include "geometry/pose_recovery.h"
#include "neuropnp/network.h"
#include "neuropnp/solver.h"
#include "tracking/pose_tracker.h"

namespace neuropose::tracking {
namespace {

constexpr double kDeg = M_PI / 180;

geometry::Pose PoseAt(double s) {
  // A constant turn of 30°/s about a fixed axis and a constant drift: what the model predicts
  // exactly.
  geometry::Pose pose;
  pose.R = Eigen::AngleAxisd(30 * kDeg * s, Eigen::Vector3d(1, 2, 3).normalized()) *
           Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX());
  pose.t = Eigen::Vector3d(0.1 + 0.2 * s, -0.05 * s, 4.0 + 0.3 * s);
  return pose;
}

geometry::PoseUncertainty Tight() {
  geometry::PoseUncertainty u;
  u.covariance = geometry::Matrix6d::Identity() * 1e-8;
  return u;
}

int64_t Us(double s) { return static_cast<int64_t>(std::llround(s * 1e6)); }

TEST(PoseTrackerTest, PredictsConstantVelocityMotion) {
  PoseTracker tracker;
  EXPECT_FALSE(tracker.Predict(0).has_value());  // nothing to predict from yet
  const double dt = 1.0 / 30;
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(tracker.Update(Us(k * dt), PoseAt(k * dt), Tight(), 20, k > 0),
              k > 0 ? TrackState::kTracking : TrackState::kAcquired);
  }
  const std::optional<Prediction> next = tracker.Predict(Us(6 * dt));
  ASSERT_TRUE(next.has_value());
  EXPECT_LT(geometry::RotationErrorDeg(next->pose.R, PoseAt(6 * dt).R), 0.01);
  EXPECT_LT((next->pose.t - PoseAt(6 * dt).t).norm(), 1e-4);
  EXPECT_EQ(next->min_inliers, 10);  // half of the last pose's inliers
  EXPECT_NEAR(tracker.velocity().head<3>().norm(), 30 * kDeg, 1e-3);
  // A dropped frame is a longer step of the same motion.
  const std::optional<Prediction> later = tracker.Predict(Us(9 * dt));
  ASSERT_TRUE(later.has_value());
  EXPECT_LT(geometry::RotationErrorDeg(later->pose.R, PoseAt(9 * dt).R), 0.02);
}

TEST(PoseTrackerTest, WithoutTimesPredictsTheLastPose) {
  PoseTracker tracker;
  tracker.Update(std::nullopt, PoseAt(0), Tight(), 20, false);
  tracker.Update(std::nullopt, PoseAt(1), Tight(), 20, true);
  const std::optional<Prediction> next = tracker.Predict(std::nullopt);
  ASSERT_TRUE(next.has_value());
  EXPECT_LT(geometry::RotationErrorDeg(next->pose.R, PoseAt(1).R), 1e-9);
  EXPECT_EQ(tracker.velocity().norm(), 0);
}

TEST(PoseTrackerTest, CoastsThroughShortGapsAndStartsOverAfterLongOnes) {
  PoseTracker tracker({.coast_s = 0.5});
  tracker.Update(Us(0), PoseAt(0), Tight(), 20, false);
  EXPECT_EQ(tracker.Update(Us(0.1), std::nullopt, std::nullopt, 0, false), TrackState::kLost);
  EXPECT_TRUE(tracker.Predict(Us(0.2)).has_value());   // a short gap: still predicted
  EXPECT_FALSE(tracker.Predict(Us(0.6)).has_value());  // too long since the last pose
  EXPECT_EQ(tracker.Update(Us(0.7), std::nullopt, std::nullopt, 0, false), TrackState::kLost);
  EXPECT_FALSE(tracker.has_pose());  // the object may come back anywhere
  EXPECT_EQ(tracker.Update(Us(0.8), PoseAt(0.8), Tight(), 20, false), TrackState::kAcquired);
  EXPECT_TRUE(tracker.Predict(Us(0.85)).has_value());
}

TEST(PoseTrackerTest, AnAcquiredJumpRestartsTheMotionAndALateFrameIsNotUsed) {
  PoseTracker tracker;
  for (int k = 0; k < 4; ++k) tracker.Update(Us(k * 0.03), PoseAt(k * 0.03), Tight(), 20, k > 0);
  EXPECT_GT(tracker.velocity().head<3>().norm(), 0.4);
  geometry::Pose elsewhere = PoseAt(0);
  elsewhere.R = Eigen::AngleAxisd(2.0, Eigen::Vector3d::UnitY()) * elsewhere.R;
  EXPECT_EQ(tracker.Update(Us(0.12), elsewhere, Tight(), 20, false), TrackState::kAcquired);
  EXPECT_EQ(tracker.velocity().norm(), 0);  // restarted at the new pose
  // A job that finished late: its frame is older than the filter's pose.
  EXPECT_EQ(tracker.Update(Us(0.10), PoseAt(0.10), Tight(), 20, true), TrackState::kTracking);
  const std::optional<Prediction> next = tracker.Predict(Us(0.12));
  ASSERT_TRUE(next.has_value());
  EXPECT_LT(geometry::RotationErrorDeg(next->pose.R, elsewhere.R), 1e-6);
}

TEST(TrackedFrameChecksTest, OneObjectAndIncreasingTimes) {
  const std::vector<Eigen::Vector3d> object = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  std::vector<Eigen::Vector3d> other = object;
  other[1].x() = 2;
  TrackedFrameChecks checks;
  EXPECT_TRUE(checks.Check(object, 100).ok());
  EXPECT_EQ(checks.Check(other, 200).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(checks.Check(object, 100).code(), absl::StatusCode::kInvalidArgument);  // same time
  EXPECT_EQ(checks.Check(object, 50).code(), absl::StatusCode::kInvalidArgument);   // back
  EXPECT_EQ(checks.Check(object, std::nullopt).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(checks.Check(object, 200).ok());  // refusals left the checks as they were
  TrackedFrameChecks untimed;
  EXPECT_TRUE(untimed.Check(object, std::nullopt).ok());
  EXPECT_EQ(untimed.Check(object, 5).code(), absl::StatusCode::kInvalidArgument);
}

TEST(NetworkParametersTest, RecoverPoseUndoesPoseToNetworkParameters) {
  const eval::SequenceFrame frame = eval::SmoothSequence({}, 3).front();
  absl::StatusOr<neuropnp::NeuroPnPNetwork> network =
      neuropnp::BuildNetwork(frame.instance.problem, neuropnp::NeuroPnPOptions{});
  ASSERT_TRUE(network.ok()) << network.status();
  for (double norm : {1.0, 10.0}) {
    const geometry::Vector12d p =
        neuropnp::PoseToNetworkParameters(frame.instance.truth, network->data, norm);
    EXPECT_NEAR(p.norm(), norm, 1e-9);
    absl::StatusOr<geometry::Pose> back = geometry::RecoverPose(p, network->data);
    ASSERT_TRUE(back.ok());
    EXPECT_LT(geometry::RotationErrorDeg(back->R, frame.instance.truth.R), 1e-6);
    EXPECT_LT((back->t - frame.instance.truth.t).norm(), 1e-6);
  }
}

std::vector<std::string> AllBackends() { return backends::BackendNames(); }

std::string TestName(const testing::TestParamInfo<std::string>& param) {
  std::string name = param.param;
  for (char& c : name) c = std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return name;
}

class SolveFromGuessTest : public testing::TestWithParam<std::string> {};

TEST_P(SolveFromGuessTest, AGoodGuessNeedsNoHypothesisAndABadOneReacquires) {
  backends::BackendConfig config;
  config.neuropnp = neuropnp::V2Options();
  absl::StatusOr<std::unique_ptr<backends::PoseBackend>> backend =
      backends::MakeBackend(GetParam(), config);
  ASSERT_TRUE(backend.ok());
  const eval::SequenceFrame frame = eval::SmoothSequence({}, 11)[5];
  const geometry::PnPProblem& problem = frame.instance.problem;
  // The truth nudged by 0.5° and 1 cm: what a prediction one frame ahead is off by.
  geometry::Pose near = frame.instance.truth;
  near.R = Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d::UnitX()) * near.R;
  near.t += Eigen::Vector3d(0.01, 0, 0);
  absl::StatusOr<backends::SolveResult> tracked =
      (*backend)->SolveFromGuess(problem, 1, {}, {.pose = near, .min_inliers = 10});
  ASSERT_TRUE(tracked.ok()) << tracked.status();
  EXPECT_TRUE(tracked->from_guess);
  EXPECT_EQ(tracked->hypotheses, 1);
  EXPECT_LT(geometry::RotationErrorDeg(tracked->pose.R, frame.instance.truth.R), 1.0);
  EXPECT_EQ(tracked->inliers, geometry::ReprojectionInliers(problem, tracked->pose));
  EXPECT_TRUE(tracked->uncertainty.has_value());

  geometry::Pose far = frame.instance.truth;
  far.R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()) * far.R;
  absl::StatusOr<backends::SolveResult> reacquired =
      (*backend)->SolveFromGuess(problem, 1, {}, {.pose = far, .min_inliers = 10});
  ASSERT_TRUE(reacquired.ok()) << reacquired.status();
  EXPECT_FALSE(reacquired->from_guess);
  EXPECT_LT(geometry::RotationErrorDeg(reacquired->pose.R, frame.instance.truth.R), 3.0);
}

INSTANTIATE_TEST_SUITE_P(EveryBackend, SolveFromGuessTest, testing::ValuesIn(AllBackends()),
                         TestName);

struct SequenceRun {
  std::vector<TrackState> states;
  std::vector<double> rotation_errors_deg;  // of posed, visible frames
  int wrong_poses = 0;                      // posed visible frames more than 5° off
};

SequenceRun RunTracked(const backends::PoseBackend& backend,
                       const std::vector<eval::SequenceFrame>& frames) {
  PoseTracker tracker;
  SequenceRun run;
  for (const eval::SequenceFrame& frame : frames) {
    // An occluded frame's "pose" explains random points: the tracker only sees what a solve
    // found, as in the daemon.
    const backends::TrackedSolve solved =
        backends::SolveTracked(backend, tracker, frame.instance.problem, 1, frame.t_us);
    const absl::StatusOr<backends::SolveResult>& result = solved.result;
    run.states.push_back(solved.state);
    if (result.ok() && frame.visible) {
      const double error = geometry::RotationErrorDeg(result->pose.R, frame.instance.truth.R);
      run.rotation_errors_deg.push_back(error);
      if (error > 5) ++run.wrong_poses;
    }
  }
  return run;
}

int Count(const std::vector<TrackState>& states, TrackState state) {
  return static_cast<int>(std::count(states.begin(), states.end(), state));
}

class TrackedSequenceTest : public testing::TestWithParam<std::string> {
 protected:
  std::unique_ptr<backends::PoseBackend> Backend() {
    backends::BackendConfig config;
    config.neuropnp = neuropnp::V2Options();
    return *backends::MakeBackend(GetParam(), config);
  }
};

TEST_P(TrackedSequenceTest, TracksASmoothSequenceWithDroppedFramesAndABurst) {
  eval::TrackingSequenceOptions options;
  options.duration_s = 2;
  options.drop_every = 7;
  options.burst_start_s = 1.0;
  options.burst_s = 0.1;
  const std::vector<eval::SequenceFrame> frames = eval::SmoothSequence(options, 21);
  const SequenceRun run = RunTracked(*Backend(), frames);
  EXPECT_EQ(run.states.front(), TrackState::kAcquired);
  // Most frames are tracked; the burst's 70% outliers may need re-acquisition.
  EXPECT_GE(Count(run.states, TrackState::kTracking), static_cast<int>(0.8 * frames.size()));
  EXPECT_EQ(run.wrong_poses, 0);
}

TEST_P(TrackedSequenceTest, ReacquiresAfterAnOcclusion) {
  eval::TrackingSequenceOptions options;
  options.duration_s = 2.5;
  options.occlusion_start_s = 0.8;
  options.occlusion_s = 1.0;
  const std::vector<eval::SequenceFrame> frames = eval::SmoothSequence(options, 31);
  const SequenceRun run = RunTracked(*Backend(), frames);
  size_t first_after = 0;
  while (first_after < frames.size() && frames[first_after].t_us < 1'800'000) ++first_after;
  ASSERT_LT(first_after + 3, frames.size());
  // Within 3 frames of the object's return, a pose from a full solve, then tracking.
  bool acquired = false;
  for (size_t k = first_after; k < first_after + 3; ++k) {
    acquired = acquired || run.states[k] == TrackState::kAcquired;
  }
  EXPECT_TRUE(acquired);
  EXPECT_EQ(run.states.back(), TrackState::kTracking);
  // Random points give no pose, or one that no later frame follows.
  int tracked_in_occlusion = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    if (!frames[k].visible && run.states[k] == TrackState::kTracking) ++tracked_in_occlusion;
  }
  EXPECT_LE(tracked_in_occlusion, 1);
  EXPECT_EQ(run.wrong_poses, 0);
}

INSTANTIATE_TEST_SUITE_P(Backends, TrackedSequenceTest,
                         testing::Values("cpu", "opencv-epnp", "opengv"), TestName);

}  // namespace
}  // namespace neuropose::tracking
