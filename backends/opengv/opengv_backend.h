// `opengv`: Kneip's P3P inside OpenGV's RANSAC on bearing vectors, then OpenGV's nonlinear
// refinement on the inliers (which stands in for the EPnP refit the other methods get). A
// classical peer for every table; not a network.
#pragma once

#include "backends/backend.h"

namespace neuropose::backends::opengv {

struct OpengvSettings {
  int iterations = 100;
  double confidence = 0.99;
  // Runs absolute_pose::optimize_nonlinear on the RANSAC inliers.
  bool refine = true;
};

class OpengvBackend final : public PoseBackend {
 public:
  explicit OpengvBackend(OpengvSettings settings) : settings_(settings) {}

  std::string_view name() const override { return "opengv"; }
  // The pixel threshold becomes OpenGV's angular one, 1 - cos(atan(px / sqrt(fx fy))); `seed`
  // seeds its sampler.
  absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                    uint64_t seed) const override;

 private:
  OpengvSettings settings_;
};

}  // namespace neuropose::backends::opengv
