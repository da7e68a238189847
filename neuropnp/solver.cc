#include "neuropnp/solver.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/epnp_refinement.h"
#include "geometry/metrics.h"
#include "geometry/pose_recovery.h"
#include "geometry/problem_validation.h"
#include "neuropnp/sampling.h"

namespace neuropose::neuropnp {
namespace {

struct Candidate {
  geometry::Vector12d p = geometry::Vector12d::Zero();
  std::vector<int> inliers;
  double cost = std::numeric_limits<double>::infinity();
  bool valid = false;
};

// v2 keeps this many runners-up behind the best: the best hypothesis' pose can explain nothing
// (a projective DLT that no rotation fits), so the refit goes down the list until a pose is as
// supported as the best hypothesis was, and the most supported pose wins (16: at 50% outliers
// on real FRESH, 4 left 3 of 60 solves without a pose and 16 left 1, 3-run eval).
constexpr size_t kRunnersUp = 16;

bool Better(const Verdict& verdict, const Candidate& best) {
  if (!best.valid) return true;
  if (verdict.inliers.size() != best.inliers.size()) {
    return verdict.inliers.size() > best.inliers.size();
  }
  return verdict.truncated_cost < best.cost;
}

// Verifies a generated hypothesis and books the work of its sampling, pose generation and
// verification phases.
Verdict VerifyAndAccount(Executor& executor, const Topology& topology,
                         const PoseHypothesis& hypothesis, NeuroPnPResult& result, int64_t& steps) {
  result.inverse_iterations += hypothesis.inverse_iterations;
  result.gradient_steps += hypothesis.gradient_steps;
  const cost::WorkCounts sampling = SamplingWork(topology, hypothesis.gated);
  result.work += sampling;
  result.work += hypothesis.work;
  Verdict verdict = executor.Verify(hypothesis.p);
  result.work += verdict.work;
  steps += sampling.time_steps + hypothesis.work.time_steps + verdict.work.time_steps;
  return verdict;
}

// Hypotheses for `confidence` when one draw is clean with chance `good`.
int HypothesesFor(double good, double confidence) {
  if (good >= 1) return 1;
  // log1p keeps tiny probabilities from rounding to log(1) = 0.
  const double needed = std::log(1 - confidence) / std::log1p(-good);
  if (!(good > 0) || !std::isfinite(needed) || needed >= std::numeric_limits<int>::max()) {
    return std::numeric_limits<int>::max();
  }
  return std::max(1, static_cast<int>(std::ceil(needed)));
}

int AdaptiveBudget(const NeuroPnPNetwork& network, const std::vector<int>& inliers) {
  const NeuroPnPOptions& o = network.options;
  const int count = static_cast<int>(inliers.size());
  if (o.network != NetworkVersion::kV2) {
    return RequiredHypotheses(network.correspondences, count, network.sampling_probability,
                              o.confidence);
  }
  if (!network.weights.empty()) {
    return RequiredWeightedSampleHypotheses(network.weights, inliers, o.sample_size, o.confidence);
  }
  return RequiredExactSampleHypotheses(network.correspondences, count, o.sample_size, o.confidence);
}

// Local optimization: the network refits on the best inlier set (gated by it, warm-started from
// its p). paper: while that grows the set, at most `rounds`; v2: until the set stops changing.
absl::Status LocallyOptimize(const NeuroPnPNetwork& network, Executor& executor,
                             const StopCondition& stop, int hypothesis_budget, int rounds,
                             Candidate& best, NeuroPnPResult& result) {
  const NeuroPnPOptions& options = network.options;
  const bool v2 = options.network == NetworkVersion::kV2;
  for (int round = 0; round < rounds; ++round) {
    if (static_cast<int>(best.inliers.size()) < geometry::kMinCorrespondences) break;
    RETURN_IF_ERROR(stop.Check(result.hypotheses, hypothesis_budget));
    PoseRequest request;
    request.gates.assign(static_cast<size_t>(network.correspondences), 0);
    for (int i : best.inliers) request.gates[static_cast<size_t>(i)] = 1;
    request.warm_start = best.p;
    const PoseHypothesis hypothesis = executor.GeneratePoses({&request, 1}).front();
    ++result.local_optimization_rounds;
    Verdict verdict = VerifyAndAccount(executor, executor.topology(), hypothesis, result,
                                       result.local_optimization_steps);
    const bool grew = verdict.inliers.size() > best.inliers.size();
    const bool same = verdict.inliers == best.inliers;
    if (!Better(verdict, best) && !(v2 && same)) break;
    best = {hypothesis.p, std::move(verdict.inliers), verdict.truncated_cost, true};
    if (v2 ? same : !grew) break;
  }
  return absl::OkStatus();
}

// Keeps the kRunnersUp best of the candidates offered, best first.
void OfferRunnerUp(Candidate candidate, std::vector<Candidate>& runners_up) {
  const auto worse = [](const Candidate& a, const Candidate& b) {
    return a.inliers.size() != b.inliers.size() ? a.inliers.size() > b.inliers.size()
                                                : a.cost < b.cost;
  };
  runners_up.insert(std::upper_bound(runners_up.begin(), runners_up.end(), candidate, worse),
                    std::move(candidate));
  if (runners_up.size() > kRunnersUp) runners_up.pop_back();
}

// v2's final refit: EPnP on the inliers, re-verified by reprojection, refit again while the set
// changes (at most options.refit_rounds); the inliers are always those of the returned pose.
struct Refit : geometry::VerifiedRefit {
  geometry::Vector12d p = geometry::Vector12d::Zero();
};

Refit RefitAndReverify(const geometry::PnPProblem& problem, const NeuroPnPOptions& options,
                       const geometry::Pose& start, std::vector<int> fit_on) {
  Refit out;
  static_cast<geometry::VerifiedRefit&>(out) = geometry::RefitUntilStable(
      problem, start, std::move(fit_on), options.refine_with_epnp ? options.refit_rounds : 0,
      geometry::RefitMethod::kEpnp);
  return out;
}

// v2's last step: of the best hypothesis and its runners-up, the pose that after the
// re-verified refit explains the most correspondences (the earlier on ties), into `result`, and
// only if that is at least 6 (NOT_FOUND otherwise): a DLT of a degenerate sample, projected onto
// a rotation, can explain nothing. A pose that explains as many as the network verified for the
// best hypothesis ends the search (the usual case: the first).
absl::Status ChooseRefitPose(const NeuroPnPNetwork& network, const geometry::PnPProblem& problem,
                             Candidate best, std::vector<Candidate> runners_up,
                             NeuroPnPResult& result) {
  const NeuroPnPOptions& options = network.options;
  std::optional<Refit> chosen;
  const size_t enough = std::max(best.inliers.size(), size_t{geometry::kMinCorrespondences});
  runners_up.insert(runners_up.begin(), std::move(best));
  for (Candidate& candidate : runners_up) {
    if (chosen && chosen->inliers.size() >= enough) break;
    absl::StatusOr<geometry::Pose> pose = geometry::RecoverPose(candidate.p, network.data);
    if (!pose.ok()) continue;
    Refit refit = RefitAndReverify(problem, options, *pose, std::move(candidate.inliers));
    refit.p = candidate.p;
    if (!chosen || refit.inliers.size() > chosen->inliers.size()) chosen = std::move(refit);
  }
  if (!chosen || static_cast<int>(chosen->inliers.size()) < geometry::kMinCorrespondences) {
    return absl::NotFoundError(absl::StrCat(
        "the best pose explains ", chosen ? chosen->inliers.size() : 0, " of ",
        network.correspondences, " correspondences within the threshold; a pose needs ",
        geometry::kMinCorrespondences));
  }
  result.pose = chosen->pose;
  result.p = chosen->p;
  result.inliers = std::move(chosen->inliers);
  result.refined = chosen->refined;
  return absl::OkStatus();
}

// The paper's last step: the best hypothesis' pose with its inliers, refit by EPnP on them
// (options.refine_with_epnp), into `result`.
absl::Status PaperPose(const NeuroPnPNetwork& network, const geometry::PnPProblem& problem,
                       const Candidate& best, NeuroPnPResult& result) {
  ASSIGN_OR_RETURN(geometry::Pose pose, geometry::RecoverPose(best.p, network.data));
  result.pose = pose;
  result.p = best.p;
  result.inliers = best.inliers;
  if (network.options.refine_with_epnp) {
    if (absl::StatusOr<geometry::Pose> refined = geometry::RefineWithEpnp(problem, result.inliers);
        refined.ok()) {
      result.pose = *refined;
      result.refined = true;
    }
  }
  return absl::OkStatus();
}

// The guess as the first hypothesis (SolveNeuroPnP's header): true when its refit is the result.
// Otherwise `best` is the guess (when it explained any correspondence) and `result` keeps only
// the counts of the work done.
absl::StatusOr<bool> StartFromGuess(const NeuroPnPNetwork& network,
                                    const geometry::PnPProblem& problem, Executor& executor,
                                    const StopCondition& stop, const geometry::PoseGuess& guess,
                                    Candidate& best, NeuroPnPResult& result) {
  const NeuroPnPOptions& options = network.options;
  const geometry::Vector12d p = PoseToNetworkParameters(guess.pose, network.data, options.norm);
  ++result.hypotheses;
  Verdict verdict = executor.Verify(p);
  result.work += verdict.work;
  result.hypothesis_steps.push_back(verdict.work.time_steps);
  Candidate candidate{p, std::move(verdict.inliers), verdict.truncated_cost, true};
  const auto give_up = [&] {
    if (!candidate.inliers.empty()) best = std::move(candidate);
    result.inliers.clear();
    result.refined = false;
    return false;
  };
  if (static_cast<int>(candidate.inliers.size()) < guess.min_inliers) return give_up();
  Candidate refit = candidate;
  RETURN_IF_ERROR(LocallyOptimize(network, executor, stop, options.hypotheses,
                                  std::max(2, options.local_optimization_rounds), refit, result));
  const absl::Status posed = options.network == NetworkVersion::kV2
                                 ? ChooseRefitPose(network, problem, refit, {}, result)
                                 : PaperPose(network, problem, refit, result);
  if (!posed.ok() || static_cast<int>(result.inliers.size()) < guess.min_inliers) {
    return give_up();
  }
  result.from_guess = true;
  return true;
}

}  // namespace

geometry::Vector12d PoseToNetworkParameters(const geometry::Pose& pose,
                                            const geometry::NormalizedCorrespondences& data,
                                            double norm) {
  geometry::Matrix34d P;
  P.leftCols<3>() = pose.R;
  P.col(3) = pose.t;
  const geometry::Matrix34d normalized =
      data.image_transform.AsMatrix() * P * data.object_transform.AsMatrix().inverse();
  geometry::Vector12d p = geometry::ToParameterVector(normalized);
  p *= norm / p.norm();
  return geometry::CheiralSign(p, data.object) * p;
}

int RequiredExactSampleHypotheses(int correspondences, int inliers, int m, double confidence) {
  return HypothesesFor(CleanSampleProbability(correspondences, inliers, m), confidence);
}

int RequiredWeightedSampleHypotheses(std::span<const double> weights, std::span<const int> inliers,
                                     int m, double confidence) {
  return HypothesesFor(CleanSampleLowerBound(weights, inliers, m), confidence);
}

int RequiredHypotheses(int correspondences, int inliers, double q, double confidence) {
  const int outliers = correspondences - inliers;
  // P[Binomial(inliers, q) >= 6] = 1 - sum_{k<6} C(inliers, k) q^k (1-q)^(inliers-k).
  double below = 0;
  double term = std::pow(1 - q, inliers);  // k = 0
  for (int k = 0; k < geometry::kMinCorrespondences && k <= inliers; ++k) {
    below += term;
    if (q >= 1) break;
    term *= static_cast<double>(inliers - k) / (k + 1) * q / (1 - q);
  }
  if (q >= 1) below = inliers >= geometry::kMinCorrespondences ? 0 : 1;
  const double good = std::pow(1 - q, outliers) * std::max(0.0, 1 - below);
  return HypothesesFor(good, confidence);
}

absl::StatusOr<NeuroPnPResult> SolveNeuroPnP(const NeuroPnPNetwork& network,
                                             const geometry::PnPProblem& problem,
                                             Executor& executor, const StopCondition& stop,
                                             const geometry::PoseGuess* guess) {
  const NeuroPnPOptions& options = network.options;
  const Topology& topology = executor.topology();
  NeuroPnPResult result;
  Candidate best;
  const bool v2 = options.network == NetworkVersion::kV2;
  std::vector<Candidate> runners_up;  // v2 only
  int hypothesis_budget = options.hypotheses;
  const int batch = std::max(1, executor.preferred_batch());
  if (guess != nullptr) {
    ASSIGN_OR_RETURN(bool from_guess,
                     StartFromGuess(network, problem, executor, stop, *guess, best, result));
    if (from_guess) return result;
  }

  while (result.hypotheses < hypothesis_budget) {
    RETURN_IF_ERROR(stop.Check(result.hypotheses, hypothesis_budget));
    const int count = std::min(batch, hypothesis_budget - result.hypotheses);
    std::vector<PoseRequest> requests(static_cast<size_t>(count));
    for (auto& request : requests) request.gates = executor.Sample();
    const std::vector<PoseHypothesis> hypotheses = executor.GeneratePoses(requests);
    // Verify in draw order and stop at the first hypothesis that meets the adaptive bound,
    // so the result does not depend on the batch size.
    for (const PoseHypothesis& hypothesis : hypotheses) {
      if (result.hypotheses >= hypothesis_budget) break;
      ++result.hypotheses;
      Verdict verdict = VerifyAndAccount(executor, topology, hypothesis, result,
                                         result.hypothesis_steps.emplace_back(0));
      const bool better = Better(verdict, best);
      Candidate candidate{hypothesis.p, std::move(verdict.inliers), verdict.truncated_cost, true};
      if (better) {
        if (v2 && best.valid) OfferRunnerUp(std::move(best), runners_up);
        best = std::move(candidate);
        if (options.adaptive_hypotheses) {
          hypothesis_budget =
              std::min(options.hypotheses,
                       std::max(result.hypotheses, AdaptiveBudget(network, best.inliers)));
        }
      } else if (v2 && !candidate.inliers.empty()) {
        OfferRunnerUp(std::move(candidate), runners_up);
      }
    }
  }

  if (options.local_optimization) {
    RETURN_IF_ERROR(LocallyOptimize(network, executor, stop, hypothesis_budget,
                                    options.local_optimization_rounds, best, result));
  }

  if (!best.valid || best.inliers.empty()) {
    return absl::NotFoundError("no hypothesis explained any correspondence within the threshold");
  }
  if (v2) {
    RETURN_IF_ERROR(
        ChooseRefitPose(network, problem, std::move(best), std::move(runners_up), result));
    return result;
  }
  RETURN_IF_ERROR(PaperPose(network, problem, best, result));
  return result;
}

}  // namespace neuropose::neuropnp
