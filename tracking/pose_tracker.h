// Per-stream pose tracking: a constant-velocity motion model whose prediction for the next
// frame is tried first (verified and refit by the backend, PoseBackend::SolveFromGuess) before a
// full hypothesize-and-verify solve re-acquires.
//
// The motion model is a Kalman filter on SE(3), parametrized as SO(3) × R³ in the convention of
// geometry/pose_covariance.h: the state is the pose (R, t), the angular velocity ω (rad/s, in
// the camera frame: R(s + Δ) = exp([ω Δ]×) R(s)) and the velocity u of the object's origin
// (units of points3d per second: t(s + Δ) = t(s) + u Δ), and the error state is
// [δ; τ; δω; δu], δ perturbing R on the left. This is exact for an object turning about its own
// origin at a constant rate while drifting, a robot's usual case, where the screw of SE(3)'s
// exponential would move t. Process noise is white acceleration: angular of spectral density
// angular_acceleration² and linear of (linear_acceleration_per_distance · |t|)², so the
// tracker needs no unit of its own. Each measurement is weighed by its pose covariance.
//
// A PoseTracker is one stream's state; it is bounded (a 12-state filter) and thread-safe, so
// jobs of one stream may run on several workers. A pose of a frame older than the filter's last
// pose is not used (a job that finished late); nothing is shared between trackers.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "base/mutex.h"
#include "geometry/pose_covariance.h"
#include "geometry/types.h"

namespace neuropose::tracking {

// What a tracked frame's pose came from.
enum class TrackState {
  kAcquired,  // a full solve (the first frame, or the prediction did not explain the frame)
  kTracking,  // the prediction, verified on the frame and refit on the inliers it explained
  kLost,      // no pose for this frame
};
std::string_view TrackStateName(TrackState state);  // "ACQUIRED", "TRACKING", "LOST"

struct TrackerOptions {
  // The prediction is tried when it explains at least max(6, this share of the last pose's
  // inliers) of the frame's correspondences.
  double min_inlier_share = 0.5;
  // White-noise accelerations of the motion model (see above): rad/s² and 1/s² (times |t|).
  double angular_acceleration = 4.0;
  double linear_acceleration_per_distance = 1.0;
  // Frames without a pose for longer than this (or a first frame after it) start over with a
  // full solve and no motion: an object that left the view may come back anywhere.
  double coast_s = 0.5;
  // An acquired pose this far (squared Mahalanobis against the prediction, χ²(6) at 0.999)
  // from the motion model restarts the filter instead of updating it.
  double gate = 22.46;
};

// The guess a frame is first solved from.
using Prediction = geometry::PoseGuess;

class PoseTracker {
 public:
  explicit PoseTracker(TrackerOptions options = {}) : options_(options) {}

  // The prediction for a frame at `t_us` (nullopt: no time), or nullopt when a full solve
  // must acquire (no pose yet, or lost for longer than coast_s). Without times the prediction
  // is the last pose.
  std::optional<Prediction> Predict(std::optional<int64_t> t_us) const;

  // The frame at `t_us` got `pose` (nullopt: none) with `uncertainty` (nullopt: unknown; a
  // default of 1° and 1% of the distance is used) and `inliers` inliers, from the prediction
  // when `from_prediction`. Returns the frame's state.
  TrackState Update(std::optional<int64_t> t_us, const std::optional<geometry::Pose>& pose,
                    const std::optional<geometry::PoseUncertainty>& uncertainty, int inliers,
                    bool from_prediction);

  // Update for a frame without a pose (the object not seen, or no solve found one).
  TrackState Missed(std::optional<int64_t> t_us) {
    return Update(t_us, std::nullopt, std::nullopt, 0, false);
  }

  // For tests and figures: the filter's velocity (ω, u) and whether it holds a pose.
  Eigen::Matrix<double, 6, 1> velocity() const;
  bool has_pose() const;

 private:
  using Vector12d = Eigen::Matrix<double, 12, 1>;
  using Matrix12d = Eigen::Matrix<double, 12, 12>;
  struct Filter {
    geometry::Pose pose;
    Eigen::Vector3d omega = Eigen::Vector3d::Zero();
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
    Matrix12d covariance = Matrix12d::Zero();
    std::optional<int64_t> t_us;  // of the last update
    int inliers = 0;
  };

  // The filter propagated by `dt_s` seconds (pose, velocity and covariance), and its pose alone.
  Filter Propagated(const Filter& filter, double dt_s) const;
  static geometry::Pose PredictedPose(const Filter& filter, double dt_s);
  // Seconds from the filter's last update to `t_us`; 0 without times.
  static double SecondsSince(const Filter& filter, std::optional<int64_t> t_us);
  void Restart(std::optional<int64_t> t_us, const geometry::Pose& pose,
               const geometry::Matrix6d& measurement_covariance, int inliers)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const TrackerOptions options_;
  mutable base::Mutex mu_;
  std::optional<Filter> filter_ ABSL_GUARDED_BY(mu_);
};

// The checks a tracked stream's frames of correspondences pass before they are solved: one
// object (the first frame's points3d, exactly), and times on every frame or on none, each
// later than the last. Not thread-safe: the stream's reader owns it.
class TrackedFrameChecks {
 public:
  // INVALID_ARGUMENT for times that are missing, present or not increasing against the
  // first frame's choice, FAILED_PRECONDITION for another object; a refused frame leaves the
  // checks as they were.
  absl::Status Check(const std::vector<Eigen::Vector3d>& points3d, std::optional<int64_t> t_us);

 private:
  bool started_ = false;
  std::vector<Eigen::Vector3d> object_;
  bool timed_ = false;
  std::optional<int64_t> last_t_us_;
};

}  // namespace neuropose::tracking
