// NeuroPnP described as a network (the "Process" in Lava's terms): its layers, their neuron
// counts, the synapse weights frozen when it is built for one problem, its biases, and the
// schedule the orchestration neuron chi runs. Executors (backends/cpu, backends/loihi2) step
// this description; nothing here computes dynamics. The groups and synapses themselves are in
// topology.h.
//
// Layers, for N correspondences (paper eq. "scaling", 16N + 15 neurons; topology.h has the
// groups within them):
//   sampling          N      z_i: Bernoulli neurons, on with probability 6/N per hypothesis
//   pose generation   12N+13 theta (12), gated theta'_{i,d} = z_i theta_d (12N), lambda (1)
//   verification      3N+1   2N row residuals a_r.p, N per-point residual/threshold neurons,
//                            1 inlier counter
//   orchestration     1      chi: invokes and suppresses the layers in turn
//
// Dynamics the executors implement, one time step (paper eq. "updatesteps" with gating):
//   theta'  <- z (x) theta
//   theta   <- theta - alpha (Q' theta' - mu theta - p_k + 2 lambda theta)
//   lambda  <- lambda + beta (||theta||^2 - M^2) / M^2
// (the paper writes beta (||theta||^2 - M^2); the two agree at its CPU setting M = 1, and at its
// Loihi setting M = 10 the literal rule is unstable by the bound below, 4 beta M^2 = 40 > h).
// The paper writes these as synapses sigma' = alpha [Q' - mu I | 0], Sigma'_d (the lambda-theta
// product) and Pi (the squared norm) with biases alpha p_k and -beta M^2; its printed Sigma_d
// and Pi omit the factors alpha and beta that its update rule carries, which we include.
//
// Stability of the explicit step (measured in tests/neuropnp_test.cc): linearizing the step along
// theta* gives det [[1 - alpha h, -2 alpha M], [2 beta' M, 1]] = 1 - alpha h + 4 alpha beta' M^2
// with beta' = beta / M^2, so the discrete primal-dual loop spirals outward unless the curvature
// h = theta*^T (Q + 2 lambda I) theta* / M^2 exceeds 4 beta. Inverse iteration keeps p_k near the
// DLT direction, where h ~ 1 > 0.4; an arbitrary bias p can break the bound.
//
// Schedule of one hypothesis (each line is one time step unless marked):
//   sample z; then K times { G gradient steps of Topology::hops_per_gradient_step() time steps
//   each, one per synaptic hop; install p_k+1 = M theta / ||theta|| as bias }; verify: rows a_r.p,
//   then residuals, threshold and count; the host polls theta and the count.
//
// The v2 network (NetworkVersion::kV2, options.h) replaces the inner loop by heavy-ball gradient
// descent on the DLT cost f(theta) = theta^T Q_z theta / 2, one more state per theta neuron
// (its previous value):
//   theta(t+1) = (1 + gamma) theta(t) - alpha_z Q_z theta(t) - gamma theta(t-1)
// and an install renormalizes theta(t) and theta(t-1) alike to ||theta(t)|| = M. The weights
// come from L = ||Q_z||_inf >= sigma_max(Q_z) and the chosen gap g in (0, 1]: with
// b = (1 - g)^2 / 4 and r = (1 + sqrt(1 - 4b)) / 2 (the larger root of r^2 - r + b = 0),
//   alpha_z = 1 / (r L),  gamma = b / r^2,  so that 1 + gamma = 1 / r.
// Stability and rate, per eigenpair (sigma, e) of Q_z: the component along e follows
// z^2 - (1 + gamma - alpha_z sigma) z + gamma = 0.
//   sigma = 0 (the DLT null direction): roots 1 and gamma; it is kept exactly.
//   sigma in [g L, L]: |1 + gamma - alpha_z sigma| = |1 - sigma / L| / r <= (1 - g) / r
//     = 2 sqrt(gamma), so both roots are complex with modulus sqrt(gamma) = (1 - g) / (2r)
//     ~ 1 - sqrt(2g): every such direction decays at that one rate (1/670 per step is what the
//     paper's lambda-theta loop gives; g = 1e-3 gives 1/22).
//   sigma in (0, g L): real roots, both in (gamma, 1): they decay, more slowly; these are
//     directions the sample hardly constrains.
// No sigma in [0, L] gives a root outside the unit circle, for any g in (0, 1], so the step is
// stable without the bound on h that the paper's loop needs. tests/neuropnp_v2_test.cc checks
// the rates.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "cost/work_counts.h"
#include "geometry/dlt.h"
#include "geometry/normalization.h"
#include "geometry/types.h"
#include "neuropnp/options.h"
#include "neuropnp/topology.h"

namespace neuropose::neuropnp {

// Converting a pixel threshold into the paper's constant algebraic threshold needs the depth
// weight w = (P3 . X) / ||P|| of a typical point: for a reprojection error e_i (preconditioned
// units) r_i = e_i^2 w_i^2 ||p||^2. Both point sets are centred, so far from the camera
// P ~ c [M 0; 0 0 0 1] with M the affine camera x' ~ M X', and w^2 = 1 / (1 + ||M||_F^2).
//  - kTypicalDepthWeightSq: 3/7, which holds when the projection keeps the points' spread
//    (||M||_F^2 = 2 * 2/3: a flat fronto-parallel set). A solid shrinks in projection: an
//    isotropic cloud keeps pi/4 of its mean distance, so ||M||_F^2 ~ 2.16 and w^2 ~ 0.32, and
//    3/7 admits ~1.16x the stated pixels. The paper leaves the conversion out; its network
//    here keeps 3/7 so that its figures reproduce.
//  - EstimateDepthWeightSq: the problem's own w^2, from M fitted to its points (DepthWeight).
inline constexpr double kTypicalDepthWeightSq = 3.0 / 7.0;

// 1 / (1 + ||M||_F^2) for the affine camera M of the preconditioned correspondences: the least
// median of squares over 3-point fits, then least squares reweighted by Tukey's biweight on its
// residuals, so that outliers (which do not follow M) in fewer than half of the points neither
// shrink nor inflate it. kTypicalDepthWeightSq for fewer than 4 points or when no 3-point sample
// spans 3D; a reweighting round that would leave fewer than 4 points keeps the previous M.
// Deterministic. Ignores PnPProblem::weights.
using AffineCamera = Eigen::Matrix<double, 2, 3>;
double EstimateDepthWeightSq(const geometry::NormalizedCorrespondences& data);

// One problem's instance of the network.
struct NeuroPnPNetwork {
  int correspondences = 0;
  NeuroPnPOptions options;
  // Preconditioned data, kept for the host-side steps (pose recovery and EPnP refinement).
  geometry::NormalizedCorrespondences data;
  // Synapse group sigma' before the factor alpha: Q'_i for each correspondence.
  std::vector<geometry::Matrix12d> gated_blocks;
  // Synapses from theta to the 2N row-residual neurons: A_i for each correspondence.
  std::vector<geometry::DltRowPair> verification_rows;
  // Firing probability of each sampling neuron.
  double sampling_probability = 0;
  // v2: the problem's prior per correspondence (PnPProblem::weights); empty: all alike.
  std::vector<double> weights;
  // eps_in^2 of the paper's algebraic rule, in preconditioned units.
  double algebraic_threshold_sq = 0;
  // eps^2 of the depth-weighted (reprojection) rule, in preconditioned image units.
  double reprojection_threshold_sq = 0;

  // The network's structure as an executor lays it out (the cpu executor: the paper's layout).
  Topology topology(SynapseLayout layout = SynapseLayout::kPaperDense) const {
    return Topology(correspondences, layout, options.verification, options.network);
  }
};

// Builds the network for a problem: validates it (geometry::ValidateProblem and the DLT's
// non-coplanarity), preconditions it, and fixes the synapses. INVALID_ARGUMENT on bad input.
absl::StatusOr<NeuroPnPNetwork> BuildNetwork(const geometry::PnPProblem& problem,
                                             const NeuroPnPOptions& options);

// The sigma' synapse summed over the open gates, before the factor alpha: Q_z = sum of the Q'_i
// with gates[i] != 0. Under a fixed gating mask this is all the theta' layer contributes.
geometry::Matrix12d SumGatedBlocks(const NeuroPnPNetwork& network,
                                   const std::vector<uint8_t>& gates);

// The theta step size for a hypothesis whose open gates sum to Q_z: options.alpha, or
// 1 / (||Q_z||_inf + 1) with options.scale_step_to_spectrum.
double StepSize(const NeuroPnPOptions& options, const geometry::Matrix12d& gated_sum);

// The v2 weights for a hypothesis whose open gates sum to Q_z (see the header comment).
struct HeavyBallWeights {
  double step = 0;      // alpha_z, on the Q_z synapse
  double self = 0;      // 1 + gamma, theta(t) onto theta(t+1)
  double momentum = 0;  // gamma, subtracted times theta(t-1)
};
HeavyBallWeights V2Weights(const NeuroPnPOptions& options, const geometry::Matrix12d& gated_sum);
// gamma alone: it depends on g only.
double V2Momentum(const NeuroPnPOptions& options);

// Beyond the paper: the sigma' synapse factored as Q'_i theta = vec([x]_x^T [x]_x (Theta X_i)
// X_i^T) (Theta = theta as the 3x4 camera matrix). Per correspondence it relays through 9 neurons
// (s = Theta X~, c = [x]_x s, t = [x]_x^T c) instead of 12 theta' neurons, and its weights are
// the data themselves (u, v, X~), so quantizing them keeps Q_z the exact normal matrix of
// slightly perturbed data, where rounding the 144 products of Q'_i breaks its null space.
// A gradient step then takes four synaptic hops (SynapseLayout::kFactored, topology.h).

// The work model: what each phase of the schedule costs in network terms, read off the
// topology's groups and synapses (one synaptic operation per synapse a message crosses, at one
// weight slice). `gated` is the number of sampling neurons on (|z|) for the hypothesis. v2's
// sampling is kSampleKeyBits threshold steps (sampling.h), each counted at its bound: chi's
// threshold to every z and every z above it back to chi (at most N).
cost::WorkCounts SamplingWork(const Topology& topology, int gated);
cost::WorkCounts GradientStepWork(const Topology& topology, int gated);
cost::WorkCounts InstallBiasWork(const Topology& topology);
cost::WorkCounts VerificationWork(const Topology& topology, int inliers);
// Halting (NeuroPnPOptions::halt_on_convergence) on a chip: every HaltCheckInterval steps one
// time step in which the theta neurons and lambda that have not settled flag it to chi
// (`unsettled` spikes, one synapse each), which ends the inner loop when none does; and at an
// install, one step in which the 12 theta neurons send p_d * p'_d to chi for the outer test.
cost::WorkCounts InnerHaltCheckWork(const Topology& topology, int unsettled);
cost::WorkCounts OuterHaltCheckWork(const Topology& topology);

// Halting is checked every HaltCheckInterval(G) gradient steps: the largest interval <= 16 that
// divides G (so that batched executors step whole blocks on one shared grid).
int HaltCheckInterval(int gradient_steps);

}  // namespace neuropose::neuropnp
