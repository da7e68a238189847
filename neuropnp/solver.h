// The orchestration neuron's schedule: hypothesize-and-verify over an Executor, then the
// host-side pose recovery and EPnP refinement.
#pragma once

#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "neuropnp/executor.h"
#include "neuropnp/network.h"
#include "neuropnp/stop_condition.h"

namespace neuropose::neuropnp {

struct NeuroPnPResult {
  geometry::Pose pose;
  // Ascending. paper: the inliers of the best hypothesis (before refinement); v2: the
  // correspondences the returned pose reprojects within the threshold.
  std::vector<int> inliers;
  geometry::Vector12d p = geometry::Vector12d::Zero();
  // Hypothesize-and-verify rounds run (L, or fewer when adaptive).
  int hypotheses = 0;
  int local_optimization_rounds = 0;
  int64_t inverse_iterations = 0;
  int64_t gradient_steps = 0;
  // True when the final pose came from EPnP on the inliers.
  bool refined = false;
  // True when the pose came from the guess (SolveNeuroPnP's `guess`), with no hypothesis drawn.
  bool from_guess = false;
  cost::WorkCounts work;
  // Time steps of each hypothesize-and-verify round (its sampling, pose generation and
  // verification), in draw order, and of the local optimization rounds after them (each starts
  // from the best so far, so they run one after another): what a schedule that runs several
  // hypotheses at once is priced from (backends/loihi2/hypothesis_lanes.h).
  std::vector<int64_t> hypothesis_steps;
  int64_t local_optimization_steps = 0;
};

// Hypotheses needed so that, with probability `confidence`, one sample held no outlier and
// at least 6 inliers, when each of N neurons fires with probability q and `inliers` of the N
// are inliers: log(1 - confidence) / log(1 - (1-q)^(N-inliers) P[Binomial(inliers, q) >= 6]).
int RequiredHypotheses(int correspondences, int inliers, double q, double confidence);

// The same for v2's exact m-samples (sampling.h): log(1 - confidence) / log(1 - C(I, m) / C(N, m)).
int RequiredExactSampleHypotheses(int correspondences, int inliers, int m, double confidence);
// And for weighted m-samples, from CleanSampleLowerBound (so never fewer than needed).
int RequiredWeightedSampleHypotheses(std::span<const double> weights, std::span<const int> inliers,
                                     int m, double confidence);

// Runs the network's schedule on the executor. NOT_FOUND when no hypothesis had an inlier (v2:
// when the returned pose would explain fewer than 6 correspondences);
// DEADLINE_EXCEEDED or CANCELLED when `stop` says so (checked between batches of hypotheses).
//
// With a `guess`, its pose is the first hypothesis: loaded into θ (as the projection matrix in
// the network's preconditioned coordinates, norm M) and run through the verification layer.
// When it explains at least guess->min_inliers correspondences, the network refits on them
// (local optimization, at least 2 rounds, warm-started from it) and the host's refit follows as
// for any best hypothesis; no sample is drawn and from_guess is set. Otherwise the guess stays
// the best so far and hypothesize-and-verify runs as without it (the guess counts as one of
// the L hypotheses).
absl::StatusOr<NeuroPnPResult> SolveNeuroPnP(const NeuroPnPNetwork& network,
                                             const geometry::PnPProblem& problem,
                                             Executor& executor, const StopCondition& stop = {},
                                             const geometry::PoseGuess* guess = nullptr);

// The DLT vector of `pose` in the network's preconditioned coordinates, scaled to norm `norm`
// with positive depth: what RecoverPose turns back into `pose`.
geometry::Vector12d PoseToNetworkParameters(const geometry::Pose& pose,
                                            const geometry::NormalizedCorrespondences& data,
                                            double norm);

}  // namespace neuropose::neuropnp
