#include "eval/tracking_sequence.h"

#include <cmath>

#include <Eigen/Geometry>

#include "geometry/camera.h"

namespace neuropose::eval {

std::vector<SequenceFrame> SmoothSequence(const TrackingSequenceOptions& options, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  std::uniform_real_distribution<double> phase(0, 2 * M_PI);
  geometry::CameraIntrinsics camera;
  camera.K << 800, 0, 320, 0, 800, 240, 0, 0, 1;
  std::vector<Eigen::Vector3d> landmarks;
  for (int i = 0; i < options.points; ++i) {
    landmarks.emplace_back(options.object_size * unit(rng), options.object_size * unit(rng),
                           options.object_size * unit(rng));
  }
  // The motion: a turn about an axis that itself precesses slowly, at a rate that swells and
  // ebbs, and a drift of the centre on slow sinusoids (all smooth, so a constant-velocity
  // model is right to first order).
  const Eigen::Vector3d axis0 = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)).normalized();
  const Eigen::Vector3d axis1 = axis0.cross(Eigen::Vector3d::UnitZ()).normalized();
  const double phase_rate = phase(rng), phase_axis = phase(rng), phase_x = phase(rng),
               phase_y = phase(rng), phase_z = phase(rng);
  // A uniform random rotation from `rng` (Eigen's UnitRandom draws from std::rand).
  std::normal_distribution<double> gauss;
  const Eigen::Matrix3d start = Eigen::Quaterniond(gauss(rng), gauss(rng), gauss(rng), gauss(rng))
                                    .normalized()
                                    .toRotationMatrix();
  const double rate = options.turn_deg_per_s * M_PI / 180;
  const double dt = 1.0 / options.frames_per_s;
  const int frames = static_cast<int>(std::round(options.duration_s * options.frames_per_s));
  const NoiseSetting noise{"tracking", options.sigma_px, 10.0, 50.0, options.threshold_px};
  std::uniform_real_distribution<double> u_px(0, 640), v_px(0, 480);

  std::vector<SequenceFrame> out;
  Eigen::Matrix3d R = start;
  double s = 0;
  for (int k = 0; k < frames; ++k, s += dt) {
    if (k > 0) {
      // Integrated in small steps: the rate and axis vary within a frame too.
      constexpr int kSubsteps = 8;
      for (int j = 0; j < kSubsteps; ++j) {
        const double tj = s - dt + (j + 0.5) * dt / kSubsteps;
        const double w = rate * (1 + 0.5 * std::sin(0.8 * tj + phase_rate));
        const Eigen::Vector3d axis =
            (std::cos(0.3 * tj + phase_axis) * axis0 + std::sin(0.3 * tj + phase_axis) * axis1)
                .normalized();
        R = Eigen::AngleAxisd(w * dt / kSubsteps, axis).toRotationMatrix() * R;
      }
    }
    if (options.drop_every > 0 && k % options.drop_every == options.drop_every - 1) continue;
    geometry::Pose truth;
    truth.R = R;
    truth.t = Eigen::Vector3d(0.3 * std::sin(0.5 * s + phase_x), 0.2 * std::sin(0.4 * s + phase_y),
                              options.distance * (1 + 0.15 * std::sin(0.3 * s + phase_z)));
    const bool occluded = options.occlusion_s > 0 && s >= options.occlusion_start_s &&
                          s < options.occlusion_start_s + options.occlusion_s;
    const bool burst = options.burst_s > 0 && s >= options.burst_start_s &&
                       s < options.burst_start_s + options.burst_s;
    SequenceFrame frame;
    frame.t_us = static_cast<int64_t>(std::llround(s * 1e6));
    frame.visible = !occluded;
    frame.instance = PerturbInstance(
        camera, landmarks, geometry::ProjectToPixels(camera, truth, landmarks), truth, noise,
        burst ? options.burst_outlier_ratio : options.outlier_ratio, rng);
    if (occluded) {
      for (Eigen::Vector2d& x : frame.instance.problem.points2d) x = {u_px(rng), v_px(rng)};
      frame.instance.is_outlier.assign(landmarks.size(), true);
    }
    frame.instance.problem.id = std::to_string(k);
    out.push_back(std::move(frame));
  }
  return out;
}

}  // namespace neuropose::eval
