#include "client/backend_flags.h"

#include <string>

#include "absl/flags/flag.h"

ABSL_FLAG(int, hypotheses, 0,
          "L: hypothesize-and-verify rounds (RANSAC iterations for OpenCV); 0 means the "
          "configuration's own: 100 (the paper's), 300 as the cap of --fast");
ABSL_FLAG(int, inverse_iterations, 50, "K: NeuroPnP inverse iterations per hypothesis");
ABSL_FLAG(int, gradient_steps, 1000, "G: NeuroPnP gradient steps per inverse iteration");
ABSL_FLAG(double, alpha, 0.005, "NeuroPnP theta step size");
ABSL_FLAG(double, beta, 0.1, "NeuroPnP lambda step size");
ABSL_FLAG(double, norm, 1.0, "NeuroPnP norm constraint M");
ABSL_FLAG(bool, halting, false, "NeuroPnP: end inner/outer loops once the dynamics converge");
ABSL_FLAG(bool, adaptive, false, "NeuroPnP: stop hypothesizing at --confidence");
ABSL_FLAG(double, confidence, 0.99, "Confidence of adaptive stopping (NeuroPnP and OpenCV)");
ABSL_FLAG(bool, local_optimization, false, "NeuroPnP: refit on the inliers by the network");
ABSL_FLAG(bool, spectral_step, false,
          "NeuroPnP: per-hypothesis step size 1 / (||Q_z||_inf + 1) instead of --alpha");
ABSL_FLAG(std::string, verification, "algebraic",
          "NeuroPnP verification: algebraic (paper) or reprojection");
ABSL_FLAG(bool, fast, false,
          "NeuroPnP: --halting --adaptive --local_optimization "
          "--verification=reprojection together");
ABSL_FLAG(bool, refine, true, "Final EPnP refit on the inliers (the paper's, for every method)");

namespace neuropose::client {

absl::StatusOr<backends::BackendConfig> BackendConfigFromFlags() {
  backends::BackendConfig config;
  neuropnp::NeuroPnPOptions& o = config.neuropnp;
  if (absl::GetFlag(FLAGS_fast)) o = neuropnp::FastOptions();
  const int hypotheses = absl::GetFlag(FLAGS_hypotheses);
  if (hypotheses < 0) return absl::InvalidArgumentError("--hypotheses must be >= 0");
  if (hypotheses > 0) o.hypotheses = hypotheses;
  o.inverse_iterations = absl::GetFlag(FLAGS_inverse_iterations);
  o.gradient_steps = absl::GetFlag(FLAGS_gradient_steps);
  o.alpha = absl::GetFlag(FLAGS_alpha);
  o.beta = absl::GetFlag(FLAGS_beta);
  o.norm = absl::GetFlag(FLAGS_norm);
  o.confidence = absl::GetFlag(FLAGS_confidence);
  o.halt_on_convergence |= absl::GetFlag(FLAGS_halting);
  o.adaptive_hypotheses |= absl::GetFlag(FLAGS_adaptive);
  o.local_optimization |= absl::GetFlag(FLAGS_local_optimization);
  o.scale_step_to_spectrum |= absl::GetFlag(FLAGS_spectral_step);
  const std::string verification = absl::GetFlag(FLAGS_verification);
  if (verification == "reprojection") {
    o.verification = neuropnp::Verification::kReprojection;
  } else if (verification != "algebraic") {
    return absl::InvalidArgumentError("--verification must be algebraic or reprojection");
  }
  if (o.inverse_iterations < 1 || o.gradient_steps < 1) {
    return absl::InvalidArgumentError("--inverse_iterations and --gradient_steps must be >= 1");
  }
  if (!(o.confidence > 0 && o.confidence < 1)) {
    return absl::InvalidArgumentError("--confidence must be in (0, 1)");
  }
  if (!(o.alpha > 0) || !(o.beta > 0) || !(o.norm > 0)) {
    return absl::InvalidArgumentError("--alpha, --beta and --norm must be positive");
  }
  if (hypotheses > 0) config.ransac_iterations = hypotheses;
  config.ransac_confidence = o.confidence;
  config.refine_with_epnp = absl::GetFlag(FLAGS_refine);
  return config;
}

absl::StatusOr<std::unique_ptr<backends::PoseBackend>> MakeMethod(
    const std::string& label, const backends::BackendConfig& config) {
  if (label != "cpu-fast") return backends::MakeBackend(label, config);
  backends::BackendConfig fast = config;
  fast.neuropnp = neuropnp::FastOptions();
  return backends::MakeBackend("cpu", fast);
}

}  // namespace neuropose::client
