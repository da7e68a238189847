#include "backends/opengv/opengv_backend.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>

#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

#include "base/status_macros.h"
#include "geometry/camera.h"
#include "geometry/problem_validation.h"

namespace neuropose::backends::opengv {
namespace {

using PoseProblem = ::opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem;

// OpenGV seeds its sampler from the clock or from one constant; this one takes the solve's
// seed, so that a seed gives one answer.
class SeededPoseProblem final : public PoseProblem {
 public:
  SeededPoseProblem(::opengv::absolute_pose::CentralAbsoluteAdapter& adapter, uint64_t seed)
      : PoseProblem(adapter, PoseProblem::KNEIP, false) {
    rng_alg_.seed(static_cast<std::mt19937::result_type>(seed));
    rng_gen_ = std::make_shared<std::function<int()>>(std::bind(*rng_dist_, rng_alg_));
  }
};

}  // namespace

absl::StatusOr<SolveResult> OpengvBackend::Solve(const geometry::PnPProblem& problem,
                                                 uint64_t seed) const {
  const Stopwatch stopwatch;
  RETURN_IF_ERROR(geometry::ValidateProblem(problem));
  const std::vector<Eigen::Vector2d> rays =
      geometry::PixelsToNormalized(problem.camera, problem.points2d);
  ::opengv::bearingVectors_t bearings;
  ::opengv::points_t points;
  for (size_t i = 0; i < rays.size(); ++i) {
    bearings.push_back(rays[i].homogeneous().normalized());
    points.push_back(problem.points3d[i]);
  }
  ::opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
  ::opengv::sac::Ransac<PoseProblem> ransac;
  ransac.sac_model_ = std::make_shared<SeededPoseProblem>(adapter, seed);
  const double angle =
      std::atan(problem.threshold_px / geometry::GeometricMeanFocal(problem.camera));
  ransac.threshold_ = 1.0 - std::cos(angle);
  ransac.max_iterations_ = settings_.iterations;
  ransac.probability_ = settings_.confidence;
  if (!ransac.computeModel() || ransac.inliers_.empty()) {
    return absl::NotFoundError("no hypothesis explained any correspondence within the threshold");
  }
  // OpenGV's model is the camera in the object frame: a bearing is R^T (X - t).
  ::opengv::transformation_t camera = ransac.model_coefficients_;
  SolveResult result;
  result.backend = std::string(name());
  result.inliers = ransac.inliers_;
  std::sort(result.inliers.begin(), result.inliers.end());
  if (settings_.refine && result.inliers.size() >= 3) {
    adapter.sett(camera.col(3));
    adapter.setR(camera.block<3, 3>(0, 0));
    camera = ::opengv::absolute_pose::optimize_nonlinear(adapter, result.inliers);
    result.refined = true;
  }
  const Eigen::Matrix3d R = camera.block<3, 3>(0, 0);
  result.pose.R = R.transpose();
  result.pose.t = -R.transpose() * camera.col(3);
  if (!result.pose.R.allFinite() || !result.pose.t.allFinite()) {
    return absl::NotFoundError("OpenGV returned no finite pose");
  }
  result.compute_ms = stopwatch.ElapsedMs();
  return result;
}

}  // namespace neuropose::backends::opengv
