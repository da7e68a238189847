// Pricing NeuroPnP on several hypothesis lanes at once (chip_mapping.h: `lanes` copies of the
// network on the chip's spare cores). The emulator computes the hypotheses one after another,
// the same hypotheses in the same order as one lane would; this turns that run's work into the
// work of a chip whose lanes take the hypotheses in rounds of `lanes`, in draw order:
//   time steps  = sum over rounds of the round's longest hypothesis, plus every step that is not
//                 a hypothesis round's (local optimization, which starts from the best so far,
//                 runs on one lane after them)
//   events      = the same active neuron updates, synaptic ops and spikes (the same work, done on
//                 other cores)
//   inactive    = every neuron of every lane is serviced every step: steps * lanes * neurons
//                 per lane, minus the active updates.
// A lane's sampling layer draws from generators of its own on a chip, so its hypotheses would
// be other samples of the same distribution; the emulator keeps one lane's stream, which makes
// the accuracy of any lane count the accuracy of one.
#pragma once

#include "cost/work_counts.h"
#include "neuropnp/solver.h"

namespace neuropose::backends::loihi2 {

// `lanes` >= 1; lanes = 1 gives result.work unchanged. `neurons_per_lane` is one copy's neuron
// count (neuropnp::Topology::neurons()).
cost::WorkCounts LanedWork(const neuropnp::NeuroPnPResult& result, int lanes, int neurons_per_lane);

}  // namespace neuropose::backends::loihi2
