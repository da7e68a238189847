#include "tracking/pose_tracker.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include "absl/strings/str_cat.h"
#include "geometry/se3.h"

namespace neuropose::tracking {
namespace {

constexpr double kDegree = M_PI / 180.0;

using geometry::So3Exp;

// Before the filter has seen two poses it knows nothing of the motion: a prior wide enough for
// the fastest turns a tracked object makes (≈ 115°/s) and a drift of half its distance per
// second.
constexpr double kInitialAngularSigma = 2.0;            // rad/s
constexpr double kInitialLinearSigmaPerDistance = 0.5;  // 1/s

}  // namespace

std::string_view TrackStateName(TrackState state) {
  switch (state) {
    case TrackState::kAcquired:
      return "ACQUIRED";
    case TrackState::kTracking:
      return "TRACKING";
    case TrackState::kLost:
      return "LOST";
  }
  return "LOST";
}

double PoseTracker::SecondsSince(const Filter& filter, std::optional<int64_t> t_us) {
  if (!t_us || !filter.t_us) return 0;
  // In double: the sender's times may be any int64, whose difference can overflow.
  return std::max(0.0, (static_cast<double>(*t_us) - static_cast<double>(*filter.t_us)) * 1e-6);
}

geometry::Pose PoseTracker::PredictedPose(const Filter& filter, double dt) {
  geometry::Pose pose = filter.pose;
  if (dt <= 0) return pose;
  pose.R = So3Exp(filter.omega * dt) * filter.pose.R;
  pose.t = filter.pose.t + filter.velocity * dt;
  return pose;
}

PoseTracker::Filter PoseTracker::Propagated(const Filter& filter, double dt) const {
  Filter out = filter;
  if (dt <= 0) return out;
  out.pose = PredictedPose(filter, dt);
  Matrix12d F = Matrix12d::Identity();
  F.block<3, 3>(0, 0) = So3Exp(filter.omega * dt);
  F.block<3, 3>(0, 6) = dt * Eigen::Matrix3d::Identity();
  F.block<3, 3>(3, 9) = dt * Eigen::Matrix3d::Identity();
  // White acceleration integrated over dt: [[dt³/3, dt²/2], [dt²/2, dt]] per axis.
  const double angular = options_.angular_acceleration * options_.angular_acceleration;
  const double linear_sigma = options_.linear_acceleration_per_distance * filter.pose.t.norm();
  const double linear = linear_sigma * linear_sigma;
  Matrix12d Q = Matrix12d::Zero();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const auto add_axis_noise = [&](int pose_row, int rate_row, double q) {
    Q.block<3, 3>(pose_row, pose_row) = q * dt * dt * dt / 3 * I;
    Q.block<3, 3>(pose_row, rate_row) = q * dt * dt / 2 * I;
    Q.block<3, 3>(rate_row, pose_row) = q * dt * dt / 2 * I;
    Q.block<3, 3>(rate_row, rate_row) = q * dt * I;
  };
  add_axis_noise(0, 6, angular);
  add_axis_noise(3, 9, linear);
  out.covariance = F * filter.covariance * F.transpose() + Q;
  return out;
}

std::optional<Prediction> PoseTracker::Predict(std::optional<int64_t> t_us) const {
  base::MutexLock lock(&mu_);
  if (!filter_) return std::nullopt;
  const double dt = SecondsSince(*filter_, t_us);
  if (dt > options_.coast_s) return std::nullopt;
  Prediction prediction;
  prediction.pose = PredictedPose(*filter_, dt);  // the covariance is not needed here
  prediction.min_inliers =
      std::max(6, static_cast<int>(std::ceil(options_.min_inlier_share * filter_->inliers)));
  return prediction;
}

void PoseTracker::Restart(std::optional<int64_t> t_us, const geometry::Pose& pose,
                          const geometry::Matrix6d& measurement_covariance, int inliers) {
  Filter filter;
  filter.pose = pose;
  filter.t_us = t_us;
  filter.inliers = inliers;
  filter.covariance.topLeftCorner<6, 6>() = measurement_covariance;
  const double linear = kInitialLinearSigmaPerDistance * pose.t.norm();
  filter.covariance.block<3, 3>(6, 6) =
      kInitialAngularSigma * kInitialAngularSigma * Eigen::Matrix3d::Identity();
  filter.covariance.block<3, 3>(9, 9) = linear * linear * Eigen::Matrix3d::Identity();
  filter_ = filter;
}

TrackState PoseTracker::Update(std::optional<int64_t> t_us,
                               const std::optional<geometry::Pose>& pose,
                               const std::optional<geometry::PoseUncertainty>& uncertainty,
                               int inliers, bool from_prediction) {
  const TrackState posed = from_prediction ? TrackState::kTracking : TrackState::kAcquired;
  base::MutexLock lock(&mu_);
  if (!pose) {
    if (filter_ && SecondsSince(*filter_, t_us) > options_.coast_s) filter_.reset();
    return TrackState::kLost;
  }
  if (filter_ && t_us && filter_->t_us && *t_us < *filter_->t_us) return posed;  // late
  geometry::Matrix6d measured = geometry::Matrix6d::Zero();
  if (uncertainty && uncertainty->covariance.allFinite()) {
    measured = uncertainty->covariance;
  } else {
    const double distance = std::max(pose->t.norm(), 1e-9);
    measured.diagonal().head<3>().setConstant(kDegree * kDegree);
    measured.diagonal().tail<3>().setConstant(1e-4 * distance * distance);
  }
  // A singular measurement (exact data) would make S singular when the filter is certain too.
  measured += 1e-12 * geometry::Matrix6d::Identity();
  const double dt = filter_ ? SecondsSince(*filter_, t_us) : 0;
  // After coast_s the motion model says nothing (Predict gave no prediction): start over.
  if (!filter_ || !t_us || !filter_->t_us || dt > options_.coast_s) {
    Restart(t_us, *pose, measured, inliers);
    return posed;
  }
  Filter predicted = Propagated(*filter_, dt);
  const geometry::Vector6d innovation = geometry::PoseError(*pose, predicted.pose);
  const geometry::Matrix6d S = predicted.covariance.topLeftCorner<6, 6>() + measured;
  const Eigen::LDLT<geometry::Matrix6d> S_factor(S);
  const double distance_sq = innovation.dot(S_factor.solve(innovation));
  if (S_factor.info() != Eigen::Success || !std::isfinite(distance_sq) ||
      (!from_prediction && distance_sq > options_.gate)) {
    Restart(t_us, *pose, measured, inliers);  // a jump the motion model cannot explain
    return posed;
  }
  // K = P Hᵀ S⁻¹ with H = [I₆ 0].
  const Eigen::Matrix<double, 12, 6> gain =
      S_factor.solve(predicted.covariance.leftCols<6>().transpose()).transpose();
  const Vector12d correction = gain * innovation;
  predicted.pose.R = So3Exp(correction.head<3>()) * predicted.pose.R;
  predicted.pose.t += correction.segment<3>(3);
  predicted.omega += correction.segment<3>(6);
  predicted.velocity += correction.tail<3>();
  Matrix12d P = predicted.covariance - gain * predicted.covariance.topRows<6>();
  predicted.covariance = 0.5 * (P + P.transpose());
  predicted.t_us = t_us;
  predicted.inliers = inliers;
  filter_ = predicted;
  return posed;
}

Eigen::Matrix<double, 6, 1> PoseTracker::velocity() const {
  base::MutexLock lock(&mu_);
  Eigen::Matrix<double, 6, 1> out = Eigen::Matrix<double, 6, 1>::Zero();
  if (filter_) out << filter_->omega, filter_->velocity;
  return out;
}

bool PoseTracker::has_pose() const {
  base::MutexLock lock(&mu_);
  return filter_.has_value();
}

absl::Status TrackedFrameChecks::Check(const std::vector<Eigen::Vector3d>& points3d,
                                       std::optional<int64_t> t_us) {
  if (!started_) {
    started_ = true;
    object_ = points3d;
    timed_ = t_us.has_value();
    last_t_us_ = t_us;
    return absl::OkStatus();
  }
  if (points3d != object_) {
    return absl::FailedPreconditionError(absl::StrCat(
        "tracking: this frame's ", points3d.size(),
        " points3d are not those of the tracked object (", object_.size(),
        " points, fixed by the first frame): a track follows one object; use a stream per "
        "object"));
  }
  if (t_us.has_value() != timed_) {
    return absl::InvalidArgumentError(
        timed_ ? "t_us: this track's frames carry times and this one has none"
               : "t_us: this track's first frame had no time: send t_us on every frame or on "
                 "none");
  }
  if (t_us && last_t_us_ && *t_us <= *last_t_us_) {
    return absl::InvalidArgumentError(
        absl::StrCat("t_us ", *t_us, " does not follow ", *last_t_us_,
                     ": a track's frame times must increase (the frame was not solved)"));
  }
  last_t_us_ = t_us;
  return absl::OkStatus();
}

}  // namespace neuropose::tracking
