// Between the library's types and the wire messages.
#include "neuropose/client.h"

namespace neuropose::client {

v1::SolveOptions ToProto(const SolveOptions& options) {
  v1::SolveOptions out;
  out.set_backend(options.backend);
  out.set_network(options.network);
  out.set_priority(options.priority);
  out.set_fallback_to_cpu(options.fallback_to_cpu);
  out.set_seed(options.seed);
  out.set_track(options.track);
  return out;
}

v1::SolveRequest ToRequest(const Problem& problem, const SolveOptions& options) {
  v1::SolveRequest request;
  request.set_id(problem.id);
  *request.mutable_options() = ToProto(options);
  v1::Correspondences& in = *request.mutable_correspondences();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) in.mutable_camera()->add_k(problem.K(r, c));
  }
  for (double d : problem.distortion) in.mutable_camera()->add_distortion(d);
  in.mutable_points2d()->Reserve(2 * static_cast<int>(problem.points2d.size()));
  for (const Eigen::Vector2d& p : problem.points2d) {
    in.add_points2d(p.x());
    in.add_points2d(p.y());
  }
  in.mutable_points3d()->Reserve(3 * static_cast<int>(problem.points3d.size()));
  for (const Eigen::Vector3d& p : problem.points3d) {
    in.add_points3d(p.x());
    in.add_points3d(p.y());
    in.add_points3d(p.z());
  }
  in.set_threshold_px(problem.threshold_px);
  for (double w : problem.weights) in.add_weights(w);
  return request;
}

Result FromProto(v1::PoseResult message) {
  Result result;
  if (message.status().code() != 0) {
    result.status = absl::Status(static_cast<absl::StatusCode>(message.status().code()),
                                 message.status().message());
  }
  result.id = message.id();
  result.sequence = message.sequence();
  result.backend = message.backend();
  const v1::Pose& pose = message.pose();
  if (pose.rotation_size() == 9) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) result.rotation(r, c) = pose.rotation(3 * r + c);
    }
  }
  if (pose.translation_size() == 3) {
    result.translation =
        Eigen::Vector3d(pose.translation(0), pose.translation(1), pose.translation(2));
  }
  result.inliers.assign(message.inliers().begin(), message.inliers().end());
  if (message.uncertainty().covariance_size() == 36) {
    Covariance covariance;
    for (int r = 0; r < 6; ++r) {
      for (int c = 0; c < 6; ++c) covariance(r, c) = message.uncertainty().covariance(6 * r + c);
    }
    result.covariance = covariance;
    result.confidence = message.uncertainty().confidence();
  }
  result.energy = {message.energy().joules(), message.energy().source(), message.energy().detail()};
  result.queue_ms = message.timing().queue_ms();
  result.compute_ms = message.timing().compute_ms();
  result.total_ms = message.timing().total_ms();
  result.track = message.track();
  result.hypotheses = static_cast<int>(message.figures().hypotheses());
  result.message = std::move(message);
  return result;
}

}  // namespace neuropose::client
