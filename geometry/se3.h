// Rigid motions as elements of SE(3): the exponential and logarithm maps and geodesic
// interpolation between two poses.
//
// A twist xi = [omega; v] (rotation vector, then translation part) maps to
// exp(xi) = [Exp(omega), V(omega) v], with Exp the Rodrigues formula and
// V = I + (1 - cos θ)/θ² [ω]x + (θ - sin θ)/θ³ [ω]x², θ = |ω|. Log is its inverse for rotation
// angles in [0, π]; at exactly π the axis sign is ambiguous and either choice is returned.
#pragma once

#include <Eigen/Core>

#include "geometry/types.h"

namespace neuropose::geometry {

using Vector6d = Eigen::Matrix<double, 6, 1>;

Pose Se3Exp(const Vector6d& twist);
// Exp(ω), the rotation part of Se3Exp: the rotation by |ω| about ω.
Eigen::Matrix3d So3Exp(const Eigen::Vector3d& rotation_vector);
Vector6d Se3Log(const Pose& pose);

// a ∘ b: first b, then a (X -> a.R (b.R X + b.t) + a.t).
Pose Compose(const Pose& a, const Pose& b);
Pose Inverse(const Pose& pose);

// The constant-twist (screw) motion from `from` (s = 0) to `to` (s = 1):
// from ∘ exp(s · log(from⁻¹ ∘ to)). s outside [0, 1] extrapolates along the same screw.
Pose InterpolatePose(const Pose& from, const Pose& to, double s);

}  // namespace neuropose::geometry
