// NeuroPnP hyper-parameters. Defaults are the source paper's CPU (Lava, float64) settings,
// Sec. "Hyperparameter settings"; everything marked "beyond the paper" is off by default.
#pragma once

#include <cstdint>

namespace neuropose::neuropnp {

// Which network the options describe. kPaper is the source paper's, bit for bit; kV2 (beyond
// the paper) changes three layers, each a network a chip can still run:
//   sampling         a k-winners-take-all over noisy sampling neurons draws exactly m distinct
//                    correspondences (sampling.h), and adaptive stopping uses that sampler's
//                    exact clean-sample probability C(I, m) / C(N, m);
//   pose generation  heavy-ball gradient descent on the DLT cost theta^T Q_z theta, with weights
//                    from the row-sum bound of Q_z, instead of the lambda-theta loop (network.h
//                    derives the weights and their stability bound); an install renormalizes
//                    theta to ||theta|| = M;
//   the refit        local optimization in the network until the inlier set stops changing,
//                    then EPnP refits re-verified by reprojection until they stop changing: the
//                    inliers returned are those the returned pose explains.
// v2 verifies by reprojection (the exact pixel threshold).
enum class NetworkVersion { kPaper, kV2 };

enum class Verification {
  // The paper's rule: r_i = ||A_i p||^2 <= eps_in^2, with a constant eps_in converted from the
  // pixel threshold (see NeuroPnPNetwork::algebraic_threshold_sq).
  kAlgebraic,
  // Beyond the paper: ||A_i p||^2 <= eps^2 (P3 . X_i)^2, which is exactly "reprojection error
  // <= threshold" and still needs no division (a product of two neuron states).
  kReprojection,
};

// How the algebraic rule converts the pixel threshold (network.h): the constant 3/7, or the
// problem's own depth weight. Only Verification::kAlgebraic uses it.
enum class DepthWeight { kConstant, kEstimated };

struct NeuroPnPOptions {
  NetworkVersion network = NetworkVersion::kPaper;
  // Step size of the theta neurons (alpha).
  double alpha = 0.005;
  // Step size of the Lagrange-multiplier neuron lambda (beta).
  double beta = 0.1;
  // Norm constraint ||theta|| = M.
  double norm = 1.0;
  // Inverse-iteration shift mu; the paper uses 0.
  double shift = 0.0;
  // K: outer (inverse) iterations per hypothesis; each re-installs theta as the bias p_k.
  int inverse_iterations = 50;
  // G: gradient steps of (theta, lambda) per inverse iteration.
  int gradient_steps = 1000;
  // L: hypothesize-and-verify rounds (the cap when adaptive_hypotheses is on).
  int hypotheses = 100;
  // Each sampling neuron z_i fires with probability min(1, expected_sample_size / N).
  double expected_sample_size = 6.0;
  Verification verification = Verification::kAlgebraic;
  DepthWeight depth_weight = DepthWeight::kConstant;
  // The paper's last step: EPnP (OpenCV) on the best hypothesis' inliers.
  bool refine_with_epnp = true;
  // Seeds the sampling layer; the same seed gives the same result.
  uint64_t seed = 0;

  // Beyond the paper: end an inner loop when the gradient has settled, max|theta(t+1) -
  // theta(t)| / alpha < inner_tolerance * M, and the norm constraint holds, |(||theta||^2 -
  // M^2)| < norm_tolerance * M^2 (checked every 16 or fewer steps, a divisor of G); end the outer
  // loop when 1 - |p_k . p_k+1| / M^2 < outer_tolerance.
  bool halt_on_convergence = false;
  double inner_tolerance = 2e-2;
  double norm_tolerance = 1e-4;
  double outer_tolerance = 1e-6;

  // Beyond the paper: per hypothesis, alpha_z = 1 / (||Q_z||_inf + 1) instead of `alpha`. The
  // row-sum bound keeps alpha_z (q_max + 2 lambda) < 2 (2 lambda ~ 1 at equilibrium), the
  // stability limit of the explicit step; the lambda-theta bound h > 4 beta M^2 does not depend
  // on alpha. On hardware this is a gain on the gated theta' payloads, not new weights.
  bool scale_step_to_spectrum = false;

  // Beyond the paper: stop once the chance of having drawn an all-inlier sample of at least
  // 6 points, given the best inlier ratio so far, reaches `confidence` (at most `hypotheses`).
  bool adaptive_hypotheses = false;
  double confidence = 0.99;

  // Beyond the paper: re-run pose generation gated by the best inlier set (warm-started from
  // the best hypothesis), while that grows the inlier set, at most local_optimization_rounds.
  bool local_optimization = false;
  int local_optimization_rounds = 3;

  // v2 only (NetworkVersion::kV2).
  // m: the distinct correspondences each hypothesis draws, 6 <= m <= N.
  int sample_size = 6;
  // g: the heavy-ball weights decay every eigen-direction of Q_z above g ||Q_z||_inf at the
  // same rate, 1 - sqrt(2 g) per step (network.h); directions below it decay slower.
  double momentum_gap = 1e-3;
  // Rounds of the final EPnP refit re-verified by reprojection.
  int refit_rounds = 5;
};

// The paper's settings with every beyond-paper option on (halting, adaptive L capped at 300, LO,
// reprojection verification, spectrum-scaled step size): the fast configuration.
inline NeuroPnPOptions FastOptions() {
  NeuroPnPOptions options;
  options.halt_on_convergence = true;
  options.adaptive_hypotheses = true;
  options.local_optimization = true;
  options.verification = Verification::kReprojection;
  options.scale_step_to_spectrum = true;
  // Adaptive stopping decides; the paper's L = 100 draws too few clean Bernoulli samples at
  // 20-30% outliers (docs/results.md), 300 brings the rotation error to EPnP-RANSAC's.
  options.hypotheses = 300;
  return options;
}

// The v2 network (NetworkVersion::kV2) with its defaults: k-WTA samples of m = 6, heavy-ball pose
// generation (G 16 steps between installs, at most K 24 installs, halting when an install moves
// p by less than outer_tolerance), adaptive stopping
// capped at L 300, local optimization until the inliers stop changing, reprojection
// verification and the re-verified EPnP refit.
inline NeuroPnPOptions V2Options() {
  NeuroPnPOptions options;
  options.network = NetworkVersion::kV2;
  options.verification = Verification::kReprojection;
  options.depth_weight = DepthWeight::kEstimated;  // for --verification algebraic
  options.inverse_iterations = 24;
  options.gradient_steps = 16;
  options.halt_on_convergence = true;
  options.adaptive_hypotheses = true;
  options.hypotheses = 300;
  options.local_optimization = true;
  options.local_optimization_rounds = 5;
  // Checked at each install (every G steps): an angle of about 1.4e-4 between installs.
  options.outer_tolerance = 1e-8;
  return options;
}

}  // namespace neuropose::neuropnp
