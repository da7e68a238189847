// The inner loop of NeuroPnP's pose-generation layer for kLanes independent hypotheses at
// once, laid out lane-minor so that each synaptic accumulation is one SIMD FMA across
// hypotheses. This is the hot path of the float64 emulation.
#pragma once

namespace neuropose::backends::cpu {

inline constexpr int kLanes = 8;
inline constexpr int kParams = 12;

struct alignas(64) GradientLanes {
  // sigma' summed over the open gates: alpha (Q_z - mu I), row-major [d * 12 + e].
  double synapse[kParams * kParams][kLanes];
  double theta[kParams][kLanes];
  // alpha p_k.
  double bias[kParams][kLanes];
  double lambda[kLanes];
  // 2 alpha_z: the lambda-theta synapse, per hypothesis.
  double two_alpha[kLanes];
  // v2 (heavy ball): theta(t-1) and the weights 1 + gamma and gamma; synapse is alpha_z Q_z.
  double previous[kParams][kLanes];
  double self[kLanes];
  double momentum[kLanes];
};

struct StepConstants {
  double beta;     // beta / M^2: the constraint violation is measured relative to M^2
  double norm_sq;  // M^2
};

// After the last step of a block: how far each lane still moves.
struct BlockChange {
  double max_theta_change[kLanes];
  double norm_error[kLanes];  // ||theta||^2 - M^2
};

// Runs `steps` >= 1 synchronous steps of
//   theta <- theta - synapse theta - 2 alpha lambda theta + bias
//   lambda <- lambda + beta (||theta||^2 - M^2)   (beta as given: already divided by M^2)
// on every lane, and reports the last step's change.
void StepGradientLanes(GradientLanes& lanes, int steps, const StepConstants& constants,
                       BlockChange& change);

// v2: runs `steps` >= 1 synchronous steps of
//   theta <- self theta - synapse theta - momentum previous,  previous <- theta
// on every lane (neuropnp/network.h derives the weights).
void StepHeavyBallLanes(GradientLanes& lanes, int steps);

}  // namespace neuropose::backends::cpu
