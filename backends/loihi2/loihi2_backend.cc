#include "backends/loihi2/loihi2_backend.h"

#include <algorithm>

#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/energy_model.h"
#include "backends/loihi2/hypothesis_lanes.h"
#include "backends/loihi2/loihi2_executor.h"
#include "backends/neuropnp_result.h"
#include "base/status_macros.h"
#include "neuropnp/network.h"
#include "neuropnp/solver.h"

namespace neuropose::backends::loihi2 {

absl::StatusOr<SolveResult> Loihi2Backend::Run(const geometry::PnPProblem& problem, uint64_t seed,
                                               const neuropnp::StopCondition& stop,
                                               const geometry::PoseGuess* guess) const {
  const Stopwatch stopwatch;
  if (options_.shift != 0) {
    return absl::InvalidArgumentError("the loihi2 backend models the shift mu = 0 only");
  }
  // Running this silently as a no-op would mislead.
  if (options_.scale_step_to_spectrum) {
    return absl::InvalidArgumentError(
        "the loihi2 backend does not model the spectral step (--spectral_step, --fast): use it "
        "with cpu");
  }
  // On a chip the lanes' hypotheses finish together: an adaptive stop mid-round is not a schedule
  // the lanes can run.
  if (lanes_ != 1 && options_.adaptive_hypotheses) {
    return absl::InvalidArgumentError(
        "the loihi2 backend prices adaptive hypotheses on one lane only (--loihi2_lanes 1)");
  }
  if (lanes_ < 0) return absl::InvalidArgumentError("hypothesis lanes must be >= 0 (0: auto)");
  neuropnp::NeuroPnPOptions options = options_;
  options.seed = seed;
  ASSIGN_OR_RETURN(neuropnp::NeuroPnPNetwork network, neuropnp::BuildNetwork(problem, options));
  Loihi2Executor executor(network, profile_, layout_);
  const neuropnp::Topology& topology = executor.topology();
  int lanes = lanes_;
  if (lanes == 0) {
    lanes = std::min(options.hypotheses, std::max(1, MaxHypothesisLanes(topology, profile_)));
  }
  ASSIGN_OR_RETURN(ChipMapping mapping, MapNeuroPnP(topology, profile_, lanes));
  ASSIGN_OR_RETURN(neuropnp::NeuroPnPResult solved,
                   neuropnp::SolveNeuroPnP(network, problem, executor, stop, guess));

  // Priced before the result is moved out of `solved`.
  cost::ChipFigures chip =
      ModelCost(LanedWork(solved, lanes, topology.neurons()), mapping, profile_);
  SolveResult result = FromNeuroPnP(std::string(name()), std::move(solved), topology.neurons());
  const OverflowCounts& overflow = executor.overflow();
  chip.problems_per_chip = ProblemsPerChip(topology, profile_) / lanes;
  chip.lanes = lanes;
  chip.saturations = overflow.state_saturations;
  chip.wraps = overflow.accumulator_wraps;
  chip.weight_clips = overflow.weight_clips;
  result.chip = std::move(chip);
  result.compute_ms = stopwatch.ElapsedMs();
  return result;
}

}  // namespace neuropose::backends::loihi2
