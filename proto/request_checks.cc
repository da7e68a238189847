#include "proto/request_checks.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/problem_validation.h"

namespace neuropose {
namespace {

absl::Status Invalid(const std::string& message) { return absl::InvalidArgumentError(message); }

template <typename Repeated>
bool AllFinite(const Repeated& values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

}  // namespace

absl::StatusOr<geometry::PnPProblem> ProblemFromRequest(const v1::SolveRequest& request,
                                                        const InputLimits& limits) {
  if (request.id().size() > 256) return Invalid("id: longer than 256 bytes");
  if (request.input_case() != v1::SolveRequest::kCorrespondences) {
    return Invalid("no input: set correspondences");
  }
  const v1::Correspondences& in = request.correspondences();
  const v1::Camera& camera = in.camera();
  if (camera.k_size() != 9) {
    return Invalid(absl::StrCat("camera.k: needs 9 values (3x3 row-major), got ", camera.k_size()));
  }
  if (!AllFinite(camera.k())) return Invalid("camera.k: values must be finite");
  if (camera.distortion_size() > 14) return Invalid("camera.distortion: more than 14 values");
  if (!AllFinite(camera.distortion())) return Invalid("camera.distortion: values must be finite");
  if (in.points2d_size() % 2 != 0) return Invalid("points2d: needs (u, v) pairs");
  if (in.points3d_size() % 3 != 0) return Invalid("points3d: needs (X, Y, Z) triples");
  const int n = in.points2d_size() / 2;
  if (n != in.points3d_size() / 3) {
    return Invalid(absl::StrCat("points2d has ", n, " points, points3d ", in.points3d_size() / 3));
  }
  if (n > limits.max_points) {
    return Invalid(
        absl::StrCat(n, " correspondences: more than this daemon's limit of ", limits.max_points));
  }
  if (!AllFinite(in.points2d()) || !AllFinite(in.points3d())) {
    return Invalid("points: coordinates must be finite");
  }
  if (!std::isfinite(in.threshold_px()) || in.threshold_px() < 0) {
    return Invalid("threshold_px: must be >= 0 (0 for the daemon's default)");
  }
  geometry::PnPProblem problem;
  problem.id = request.id();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) problem.camera.K(r, c) = camera.k(3 * r + c);
  }
  problem.camera.distortion.assign(camera.distortion().begin(), camera.distortion().end());
  problem.points2d.reserve(n);
  problem.points3d.reserve(n);
  for (int i = 0; i < n; ++i) {
    problem.points2d.emplace_back(in.points2d(2 * i), in.points2d(2 * i + 1));
    problem.points3d.emplace_back(in.points3d(3 * i), in.points3d(3 * i + 1),
                                  in.points3d(3 * i + 2));
  }
  problem.threshold_px = in.threshold_px() > 0 ? in.threshold_px() : limits.default_threshold_px;
  problem.weights.assign(in.weights().begin(), in.weights().end());
  RETURN_IF_ERROR(geometry::ValidateProblem(problem));
  return problem;
}

}  // namespace neuropose
