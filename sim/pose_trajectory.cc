#include "sim/pose_trajectory.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

#include "absl/strings/str_cat.h"
#include "geometry/se3.h"

namespace neuropose::sim {

absl::StatusOr<PoseTrajectory> PoseTrajectory::Create(std::vector<PoseKeyframe> keyframes) {
  if (keyframes.empty()) return absl::InvalidArgumentError("a trajectory needs a keyframe");
  for (size_t i = 0; i < keyframes.size(); ++i) {
    PoseKeyframe& k = keyframes[i];
    const auto error = [&](absl::string_view why) {
      return absl::InvalidArgumentError(
          absl::StrCat("keyframe ", i, " (t_us ", k.t_us, "): ", why));
    };
    if (i > 0 && k.t_us <= keyframes[i - 1].t_us) {
      return error("times must increase strictly from keyframe to keyframe");
    }
    if (!k.pose.R.allFinite() || !k.pose.t.allFinite()) return error("non-finite pose");
    const double orthonormality =
        (k.pose.R.transpose() * k.pose.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orthonormality > 1e-4 || k.pose.R.determinant() < 0) {
      return error("R is not a rotation (R^T R = I to 1e-4, det +1)");
    }
    // The nearest rotation: float-precision files (FRESH) are off by ~1e-7.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(k.pose.R,
                                                Eigen::ComputeFullU | Eigen::ComputeFullV);
    k.pose.R = svd.matrixU() * svd.matrixV().transpose();
  }
  return PoseTrajectory(std::move(keyframes));
}

geometry::Pose PoseTrajectory::At(int64_t t_us) const {
  if (t_us <= keyframes_.front().t_us) return keyframes_.front().pose;
  if (t_us >= keyframes_.back().t_us) return keyframes_.back().pose;
  const auto after = std::upper_bound(keyframes_.begin(), keyframes_.end(), t_us,
                                      [](int64_t t, const PoseKeyframe& k) { return t < k.t_us; });
  const PoseKeyframe& b = *after;
  const PoseKeyframe& a = *(after - 1);
  const double s = static_cast<double>(t_us - a.t_us) / static_cast<double>(b.t_us - a.t_us);
  return geometry::InterpolatePose(a.pose, b.pose, s);
}

}  // namespace neuropose::sim
