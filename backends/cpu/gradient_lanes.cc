#include "backends/cpu/gradient_lanes.h"

#include <cmath>

namespace neuropose::backends::cpu {
namespace {

// One step; theta_out may not alias lanes.theta.
inline void Step(GradientLanes& lanes, const StepConstants& c,
                 double (&theta_out)[kParams][kLanes]) {
  double norm_sq[kLanes] = {};
  for (int e = 0; e < kParams; ++e) {
    for (int l = 0; l < kLanes; ++l) norm_sq[l] += lanes.theta[e][l] * lanes.theta[e][l];
  }
  double decay[kLanes];
  for (int l = 0; l < kLanes; ++l) decay[l] = 1.0 - lanes.two_alpha[l] * lanes.lambda[l];
  for (int d = 0; d < kParams; ++d) {
    double acc[kLanes];
    for (int l = 0; l < kLanes; ++l) acc[l] = lanes.bias[d][l] + decay[l] * lanes.theta[d][l];
    const double(*row)[kLanes] = &lanes.synapse[d * kParams];
    for (int e = 0; e < kParams; ++e) {
      for (int l = 0; l < kLanes; ++l) acc[l] -= row[e][l] * lanes.theta[e][l];
    }
    for (int l = 0; l < kLanes; ++l) theta_out[d][l] = acc[l];
  }
  for (int l = 0; l < kLanes; ++l) lanes.lambda[l] += c.beta * (norm_sq[l] - c.norm_sq);
}

}  // namespace

void StepGradientLanes(GradientLanes& lanes, int steps, const StepConstants& constants,
                       BlockChange& change) {
  alignas(64) double next[kParams][kLanes];
  for (int t = 0; t < steps; ++t) {
    Step(lanes, constants, next);
    if (t + 1 == steps) {
      for (int l = 0; l < kLanes; ++l) change.max_theta_change[l] = 0;
      for (int d = 0; d < kParams; ++d) {
        for (int l = 0; l < kLanes; ++l) {
          change.max_theta_change[l] =
              std::fmax(change.max_theta_change[l], std::fabs(next[d][l] - lanes.theta[d][l]));
        }
      }
    }
    for (int d = 0; d < kParams; ++d) {
      for (int l = 0; l < kLanes; ++l) lanes.theta[d][l] = next[d][l];
    }
  }
  for (int l = 0; l < kLanes; ++l) {
    double norm_sq = 0;
    for (int d = 0; d < kParams; ++d) norm_sq += lanes.theta[d][l] * lanes.theta[d][l];
    change.norm_error[l] = norm_sq - constants.norm_sq;
  }
}

void StepHeavyBallLanes(GradientLanes& lanes, int steps) {
  alignas(64) double next[kParams][kLanes];
  for (int t = 0; t < steps; ++t) {
    for (int d = 0; d < kParams; ++d) {
      double acc[kLanes];
      for (int l = 0; l < kLanes; ++l) {
        acc[l] = lanes.self[l] * lanes.theta[d][l] - lanes.momentum[l] * lanes.previous[d][l];
      }
      const double(*row)[kLanes] = &lanes.synapse[d * kParams];
      for (int e = 0; e < kParams; ++e) {
        for (int l = 0; l < kLanes; ++l) acc[l] -= row[e][l] * lanes.theta[e][l];
      }
      for (int l = 0; l < kLanes; ++l) next[d][l] = acc[l];
    }
    for (int d = 0; d < kParams; ++d) {
      for (int l = 0; l < kLanes; ++l) {
        lanes.previous[d][l] = lanes.theta[d][l];
        lanes.theta[d][l] = next[d][l];
      }
    }
  }
}

}  // namespace neuropose::backends::cpu
