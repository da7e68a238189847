#include "sim/random_trajectory.h"

#include <cmath>

#include <Eigen/Geometry>

#include "geometry/se3.h"

namespace neuropose::sim {

PoseTrajectory RandomTrajectory(const objects::Camera& camera, const RandomMotionOptions& o,
                                std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> normal;
  geometry::Pose start;
  if (o.start_attitudes.empty() && o.upright_axis) {
    const Eigen::Vector3d up = o.upright_axis->normalized();
    const Eigen::Matrix3d stand =
        Eigen::Quaterniond::FromTwoVectors(up, -Eigen::Vector3d::UnitY()).toRotationMatrix();
    const double yaw = 2 * M_PI * unit(rng);
    const double heading = 2 * M_PI * unit(rng);
    const double tilt = o.max_tilt_deg * M_PI / 180 * unit(rng);
    const Eigen::Vector3d tilt_axis(std::cos(heading), 0, std::sin(heading));
    start.R = Eigen::AngleAxisd(tilt, tilt_axis).toRotationMatrix() * stand *
              Eigen::AngleAxisd(yaw, up).toRotationMatrix();
  } else if (o.start_attitudes.empty()) {
    const Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
    start.R = q.normalized().toRotationMatrix();
  } else {
    std::uniform_int_distribution<size_t> pick(0, o.start_attitudes.size() - 1);
    const Eigen::Matrix3d& anchor = o.start_attitudes[pick(rng)];
    const Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
    const double angle = o.attitude_spread_deg * M_PI / 180 * unit(rng);
    start.R = anchor * Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  }
  const double z = o.min_depth + (o.max_depth - o.min_depth) * unit(rng);
  const Eigen::Matrix3d& K = camera.intrinsics.K;
  const double u = camera.width * (0.2 + 0.6 * unit(rng));
  const double v = camera.height * (0.2 + 0.6 * unit(rng));
  start.t = Eigen::Vector3d((u - K(0, 2)) / K(0, 0) * z, (v - K(1, 2)) / K(1, 1) * z, z);
  geometry::Vector6d twist;
  Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
  const double seconds = static_cast<double>(o.duration_us) * 1e-6;
  const double rate = o.min_angular_rate + (o.max_angular_rate - o.min_angular_rate) * unit(rng);
  twist.head<3>() = axis.normalized() * rate * seconds;
  twist.tail<3>() = Eigen::Vector3d(normal(rng), normal(rng), 0.3 * normal(rng)).normalized() *
                    o.max_speed * unit(rng) * seconds;
  std::vector<PoseKeyframe> keyframes = {
      {0, start}, {o.duration_us, geometry::Compose(start, geometry::Se3Exp(twist))}};
  // The twist is in the object frame; the motion is a screw either way.
  return *PoseTrajectory::Create(std::move(keyframes));
}

}  // namespace neuropose::sim
