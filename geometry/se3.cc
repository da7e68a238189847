#include "geometry/se3.h"

#include <cmath>

#include <Eigen/Geometry>

namespace neuropose::geometry {
namespace {

Eigen::Matrix3d Hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

// Below this angle the closed forms lose precision; their Taylor series take over.
constexpr double kSmallAngle = 1e-5;

}  // namespace

Eigen::Matrix3d So3Exp(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  if (theta < kSmallAngle) {
    const Eigen::Matrix3d W = Hat(w);
    return Eigen::Matrix3d::Identity() + W + 0.5 * W * W;
  }
  return Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
}

Pose Se3Exp(const Vector6d& twist) {
  const Eigen::Vector3d w = twist.head<3>();
  const Eigen::Vector3d v = twist.tail<3>();
  const double theta = w.norm();
  const Eigen::Matrix3d W = Hat(w);
  Eigen::Matrix3d V;
  Pose pose;
  pose.R = So3Exp(w);
  if (theta < kSmallAngle) {
    V = Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 6.0;
  } else {
    const double t2 = theta * theta;
    V = Eigen::Matrix3d::Identity() + (1.0 - std::cos(theta)) / t2 * W +
        (theta - std::sin(theta)) / (t2 * theta) * W * W;
  }
  pose.t = V * v;
  return pose;
}

Vector6d Se3Log(const Pose& pose) {
  const Eigen::AngleAxisd angle_axis(pose.R);
  const double theta = angle_axis.angle();
  const Eigen::Vector3d w = theta * angle_axis.axis();
  const Eigen::Matrix3d W = Hat(w);
  Eigen::Matrix3d V_inv;
  if (theta < kSmallAngle) {
    V_inv = Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 12.0;
  } else {
    const double half = 0.5 * theta;
    // 1/θ² (1 - (θ/2) cot(θ/2)): the coefficient of [ω]x² in V⁻¹.
    const double c = (1.0 - half * std::cos(half) / std::sin(half)) / (theta * theta);
    V_inv = Eigen::Matrix3d::Identity() - 0.5 * W + c * W * W;
  }
  Vector6d twist;
  twist.head<3>() = w;
  twist.tail<3>() = V_inv * pose.t;
  return twist;
}

Pose Compose(const Pose& a, const Pose& b) {
  Pose out;
  out.R = a.R * b.R;
  out.t = a.R * b.t + a.t;
  return out;
}

Pose Inverse(const Pose& pose) {
  Pose out;
  out.R = pose.R.transpose();
  out.t = -(out.R * pose.t);
  return out;
}

Pose InterpolatePose(const Pose& from, const Pose& to, double s) {
  const Vector6d twist = Se3Log(Compose(Inverse(from), to));
  return Compose(from, Se3Exp(s * twist));
}

}  // namespace neuropose::geometry
