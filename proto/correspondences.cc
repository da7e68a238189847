#include "proto/correspondences.h"

namespace neuropose {

v1::Correspondences CorrespondencesFromProblem(const geometry::PnPProblem& problem) {
  v1::Correspondences out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.mutable_camera()->add_k(problem.camera.K(r, c));
  }
  for (double d : problem.camera.distortion) out.mutable_camera()->add_distortion(d);
  out.mutable_points2d()->Reserve(2 * static_cast<int>(problem.points2d.size()));
  for (const Eigen::Vector2d& p : problem.points2d) {
    out.add_points2d(p.x());
    out.add_points2d(p.y());
  }
  out.mutable_points3d()->Reserve(3 * static_cast<int>(problem.points3d.size()));
  for (const Eigen::Vector3d& p : problem.points3d) {
    out.add_points3d(p.x());
    out.add_points3d(p.y());
    out.add_points3d(p.z());
  }
  out.set_threshold_px(problem.threshold_px);
  for (double w : problem.weights) out.add_weights(w);
  return out;
}

}  // namespace neuropose
