#include "cli/backend_flags.h"

#include <string>

#include "absl/flags/flag.h"
#include "base/status_macros.h"

ABSL_FLAG(int, hypotheses, 0,
          "L: hypothesize-and-verify rounds (RANSAC iterations for OpenCV); 0 means the "
          "configuration's own: 100 (the paper's), 300 as the cap of --fast");
ABSL_FLAG(
    int, inverse_iterations, 0,
    "K: NeuroPnP inverse iterations per hypothesis; 0 = the backend's own (cpu 50, loihi2 10)");
ABSL_FLAG(int, gradient_steps, 0,
          "G: NeuroPnP gradient steps per inverse iteration; 0 = the backend's own (cpu 1000, "
          "loihi2 50)");
ABSL_FLAG(double, alpha, 0.005, "NeuroPnP theta step size");
ABSL_FLAG(double, beta, 0.1, "NeuroPnP lambda step size");
ABSL_FLAG(double, norm, 0, "NeuroPnP norm constraint M; 0 = the backend's own (cpu 1, loihi2 10)");
ABSL_FLAG(std::string, loihi2_layout, "factored",
          "loihi2 pose-generation synapse: factored (beyond the paper) or paper (dense sigma')");
ABSL_FLAG(int, loihi2_lanes, 1,
          "loihi2 hypothesis lanes: copies of the network on the chip's spare cores taking "
          "hypotheses at once (1: the paper's sequential schedule; 0: as many as fit)");
ABSL_FLAG(bool, halting, false, "NeuroPnP: end inner/outer loops once the dynamics converge");
ABSL_FLAG(bool, adaptive, false, "NeuroPnP: stop hypothesizing at --confidence");
ABSL_FLAG(double, confidence, 0.99, "Confidence of adaptive stopping (NeuroPnP and OpenCV)");
ABSL_FLAG(bool, local_optimization, false, "NeuroPnP: refit on the inliers by the network");
ABSL_FLAG(bool, spectral_step, false,
          "NeuroPnP: per-hypothesis step size 1 / (||Q_z||_inf + 1) instead of --alpha");
ABSL_FLAG(std::string, verification, "",
          "NeuroPnP verification: algebraic or reprojection; empty = the network's own "
          "(paper: algebraic, v2: reprojection)");
ABSL_FLAG(std::string, depth_weight, "",
          "NeuroPnP algebraic verification: how the pixel threshold is converted, constant (3/7, "
          "the paper network's) or estimated (from the problem's points); empty = the network's "
          "own (paper: constant, v2: estimated)");
ABSL_FLAG(
    std::string, network, "",
    "NeuroPnP network: paper (the source paper's, bit for bit) or v2 (exact-size samples, "
    "heavy-ball pose generation, refits until the inliers stop changing); empty: v2 for solve "
    "and pose, paper for eval and demo (whose methods name their network), the pool's own "
    "(v2 on cpu) on a daemon (--server)");
ABSL_FLAG(double, outer_tolerance, 0,
          "NeuroPnP halting: end a hypothesis' outer loop once an install moves p by less than "
          "this (1 - |p . p'| / M^2); 0 = the network's own (paper 1e-6, v2 1e-8 on cpu, 1e-5 on "
          "loihi2)");
ABSL_FLAG(int, sample_size, 0, "NeuroPnP v2: m, the correspondences per sample (>= 6); 0 = 6");
ABSL_FLAG(
    double, momentum_gap, 0,
    "NeuroPnP v2: the relative spectral gap g the heavy-ball weights are tuned for; 0 = 1e-3");
ABSL_FLAG(bool, fast, false,
          "NeuroPnP: --halting --adaptive --local_optimization "
          "--verification=reprojection together");
ABSL_FLAG(bool, refine, true, "Final EPnP refit on the inliers (the paper's, for every method)");
ABSL_FLAG(bool, polish, false,
          "Then Levenberg-Marquardt on the inliers' reprojection error: the maximum-likelihood "
          "pose, which the covariance describes best (eval methods: METHOD+ml)");

namespace neuropose::cli {

namespace {

// Applies the flags to one backend's options; values of 0 keep the backend's own.
// `v2` is the backend's own v2 configuration, taken whole with --network v2.
absl::Status ApplyFlags(neuropnp::NeuroPnPOptions& o, const neuropnp::NeuroPnPOptions& v2,
                        const std::string& default_network) {
  const std::string network =
      absl::GetFlag(FLAGS_network).empty() ? default_network : absl::GetFlag(FLAGS_network);
  if (network == "v2") {
    o = v2;
  } else if (network != "paper") {
    return absl::InvalidArgumentError("--network must be paper or v2");
  }
  if (const int m = absl::GetFlag(FLAGS_sample_size); m != 0) {
    if (network != "v2") return absl::InvalidArgumentError("--sample_size needs --network v2");
    o.sample_size = m;
  }
  if (const double gap = absl::GetFlag(FLAGS_momentum_gap); gap != 0) {
    if (network != "v2") return absl::InvalidArgumentError("--momentum_gap needs --network v2");
    o.momentum_gap = gap;
  }
  if (const double tolerance = absl::GetFlag(FLAGS_outer_tolerance); tolerance != 0) {
    if (!(tolerance > 0 && tolerance < 1)) {
      return absl::InvalidArgumentError("--outer_tolerance must be in (0, 1)");
    }
    o.outer_tolerance = tolerance;
  }
  if (absl::GetFlag(FLAGS_fast)) {
    const neuropnp::NeuroPnPOptions fast = neuropnp::FastOptions();
    o.halt_on_convergence = fast.halt_on_convergence;
    o.adaptive_hypotheses = fast.adaptive_hypotheses;
    o.local_optimization = fast.local_optimization;
    o.verification = fast.verification;
    o.scale_step_to_spectrum = fast.scale_step_to_spectrum;
    o.hypotheses = fast.hypotheses;
  }
  const int hypotheses = absl::GetFlag(FLAGS_hypotheses);
  const int inverse_iterations = absl::GetFlag(FLAGS_inverse_iterations);
  const int gradient_steps = absl::GetFlag(FLAGS_gradient_steps);
  const double norm = absl::GetFlag(FLAGS_norm);
  if (hypotheses < 0 || inverse_iterations < 0 || gradient_steps < 0 || norm < 0) {
    return absl::InvalidArgumentError(
        "--hypotheses, --inverse_iterations, --gradient_steps and --norm must be >= 0");
  }
  if (hypotheses > 0) o.hypotheses = hypotheses;
  if (inverse_iterations > 0) o.inverse_iterations = inverse_iterations;
  if (gradient_steps > 0) o.gradient_steps = gradient_steps;
  if (norm > 0) o.norm = norm;
  o.alpha = absl::GetFlag(FLAGS_alpha);
  o.beta = absl::GetFlag(FLAGS_beta);
  o.confidence = absl::GetFlag(FLAGS_confidence);
  o.halt_on_convergence |= absl::GetFlag(FLAGS_halting);
  o.adaptive_hypotheses |= absl::GetFlag(FLAGS_adaptive);
  o.local_optimization |= absl::GetFlag(FLAGS_local_optimization);
  o.scale_step_to_spectrum |= absl::GetFlag(FLAGS_spectral_step);
  const std::string verification = absl::GetFlag(FLAGS_verification);
  if (verification == "reprojection") {
    o.verification = neuropnp::Verification::kReprojection;
  } else if (verification == "algebraic") {
    o.verification = neuropnp::Verification::kAlgebraic;
  } else if (!verification.empty()) {
    return absl::InvalidArgumentError("--verification must be algebraic or reprojection");
  }
  const std::string depth_weight = absl::GetFlag(FLAGS_depth_weight);
  if (depth_weight == "constant") {
    o.depth_weight = neuropnp::DepthWeight::kConstant;
  } else if (depth_weight == "estimated") {
    o.depth_weight = neuropnp::DepthWeight::kEstimated;
  } else if (!depth_weight.empty()) {
    return absl::InvalidArgumentError("--depth_weight must be constant or estimated");
  }
  if (!(o.confidence > 0 && o.confidence < 1)) {
    return absl::InvalidArgumentError("--confidence must be in (0, 1)");
  }
  if (!(o.alpha > 0 && o.alpha <= 1) || !(o.beta > 0 && o.beta <= 100)) {
    return absl::InvalidArgumentError("--alpha must be in (0, 1] and --beta in (0, 100]");
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<backends::BackendConfig> BackendConfigFromFlags(const std::string& default_network) {
  backends::BackendConfig config;
  RETURN_IF_ERROR(ApplyFlags(config.neuropnp, neuropnp::V2Options(), default_network));
  RETURN_IF_ERROR(ApplyFlags(config.loihi2, backends::loihi2::Loihi2V2Options(), default_network));
  const std::string layout = absl::GetFlag(FLAGS_loihi2_layout);
  if (layout == "paper") {
    config.loihi2_layout = neuropnp::SynapseLayout::kPaperDense;
  } else if (layout != "factored") {
    return absl::InvalidArgumentError("--loihi2_layout must be factored or paper");
  }
  config.loihi2_lanes = absl::GetFlag(FLAGS_loihi2_lanes);
  if (config.loihi2_lanes < 0) {
    return absl::InvalidArgumentError("--loihi2_lanes must be >= 0 (0: as many as fit)");
  }
  if (const int hypotheses = absl::GetFlag(FLAGS_hypotheses); hypotheses > 0) {
    config.ransac_iterations = hypotheses;
  }
  config.ransac_confidence = absl::GetFlag(FLAGS_confidence);
  config.refine_with_epnp = absl::GetFlag(FLAGS_refine);
  config.polish_pose = absl::GetFlag(FLAGS_polish);
  return config;
}

absl::StatusOr<std::unique_ptr<backends::PoseBackend>> MakeMethod(
    const std::string& label, const backends::BackendConfig& config) {
  // METHOD+ml: the method, its final pose polished to the maximum-likelihood one.
  if (label.size() > 3 && label.ends_with("+ml")) {
    backends::BackendConfig polished = config;
    polished.polish_pose = true;
    return MakeMethod(label.substr(0, label.size() - 3), polished);
  }
  backends::BackendConfig variant = config;
  if (label == "loihi2-v2") {
    variant.loihi2 = backends::loihi2::Loihi2V2Options();
    return backends::MakeBackend("loihi2", variant);
  }
  if (label != "cpu-fast" && label != "cpu-v2") return backends::MakeBackend(label, config);
  variant.neuropnp = label == "cpu-v2" ? neuropnp::V2Options() : neuropnp::FastOptions();
  return backends::MakeBackend("cpu", variant);
}

}  // namespace neuropose::cli
