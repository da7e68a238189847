// Placing a NeuroPnP network onto the neuro-cores of one chip.
//
// The network's neuron groups and synapses are those of neuropnp/topology.h (16N + 15 neurons
// and 211N + 38 synapses in the paper's layout, 13N + 15 and 79N + 38 factored), each group a
// Lava Process of its own, placed in the topology's order. A neuron's fan-in is 12N + 2 for
// theta, N + 1 for the inlier counter, 13 for lambda and the rows, 3 for theta' and the
// residuals, 1 for z; chi's fan-out is every other neuron. These are the counts at one weight
// slice: with DatapathProfile::weight_slices = w, every data synapse (Topology::ForEachTarget's
// `data`) is stored w times (the default w = 2 makes the paper's 211N + 38 synapses 379N + 38,
// the factored 79N + 38 become 135N + 38); fan-in counts senders (input axons), so it does not
// change, synapse memory does.
//
// Placement policy (greedy, first fit in the order above):
//   - Groups do not share cores: Lava's Loihi compiler partitions each Process (net object) onto
//     cores of its own and splits it until the core constraints hold (OzU-CAST
//     LoihiScalingEfficiency notes on the Lava compiler); one NeuroPnP therefore takes at least
//     eight cores (nine with the depths); an empty group takes none.
//   - Within a group, neurons fill a core until the next one would exceed neurons_per_core or
//     synapses_per_core; synapses are stored at the receiving neuron's core, so a core's synapse
//     load is the sum of its neurons' fan-ins.
//   - A neuron whose fan-in exceeds fan_in_per_neuron, or whose synapses alone exceed a core's
//     memory, cannot be placed at all.
// Fitting is monotone in N: every fan-in, group size and core count grows with N.
//
// Hypothesis lanes: `lanes` copies of the whole network, each on cores of its own (placed one
// after the other), generate and verify that many hypotheses at once on the chip's spare cores.
// The counts above are per lane; neurons, synapses and cores scale with the lanes, the busiest
// core's shares shrink with them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/loihi2/hardware_profile.h"
#include "neuropnp/topology.h"

namespace neuropose::backends::loihi2 {

// What one neuro-core holds.
struct CoreLoad {
  int core = 0;       // index in placement order, 0-based
  std::string layer;  // the neuron group it holds (one group per core)
  int neurons = 0;
  int64_t synapses = 0;  // synapses stored here: the sum of its neurons' fan-ins
  int max_fan_in = 0;    // the largest fan-in among its neurons
  int tile = 0;          // core / cores_per_tile
  int tile_x = 0;        // mesh column (east-west)
  int tile_y = 0;        // mesh row (north-south)
};

struct ChipMapping {
  std::string profile;  // HardwareProfile::name the mapping was made for
  int correspondences = 0;
  int lanes = 1;         // copies of the network (hypothesis lanes)
  int cores = 0;         // cores used, = per_core.size()
  int neurons = 0;       // Topology::neurons(), times lanes
  int64_t synapses = 0;  // every weight slice, times lanes
  std::vector<CoreLoad> per_core;
  // Tiles used, and the bounding box of the mesh they span (row-major from tile 0).
  int tiles = 0;
  int mesh_columns = 0;
  int mesh_rows = 0;
  // The largest fan-in and fan-out, and a neuron that has it (e.g. "theta[0]", "chi").
  int max_fan_in = 0;
  std::string max_fan_in_neuron;
  int max_fan_out = 0;
  std::string max_fan_out_neuron;
  // Shares of the busiest core, for the latency model: max over cores of the core's neurons /
  // all neurons, and of the core's synapses / all synapses. In (0, 1].
  double busiest_neuron_share = 0;
  double busiest_synapse_share = 0;
  // Routing of an average spike, over every neuron that has outgoing synapses: messages sent
  // (one per destination core, the own core included when it holds targets) and tile hops
  // travelled east-west and north-south (Manhattan routing between tiles).
  double messages_per_spike = 0;
  double hops_east_west_per_spike = 0;
  double hops_north_south_per_spike = 0;
};

// Places the network `lanes` times (>= 1, else INVALID_ARGUMENT) under profile.chip.
// RESOURCE_EXHAUSTED naming the limit broken, e.g. "fan-in of theta[0] is 4106 > limit 4096",
// "needs 131 cores, the chip has 120".
absl::StatusOr<ChipMapping> MapNeuroPnP(const neuropnp::Topology& topology,
                                        const HardwareProfile& profile, int lanes = 1);
// The same for the network of `correspondences` (>= 1, else INVALID_ARGUMENT) with the paper's
// verification; a network too large for the chip's neurons is refused before it is built.
absl::StatusOr<ChipMapping> MapNeuroPnP(
    int correspondences, const HardwareProfile& profile,
    neuropnp::SynapseLayout layout = neuropnp::SynapseLayout::kPaperDense, int lanes = 1);

// The most hypothesis lanes of size N that fit one chip (0 when one does not fit).
int MaxHypothesisLanes(const neuropnp::Topology& topology, const HardwareProfile& profile);
int MaxHypothesisLanes(int correspondences, const HardwareProfile& profile,
                       neuropnp::SynapseLayout layout = neuropnp::SynapseLayout::kPaperDense);

// The largest N whose network fits one chip (0 when not even N = 1 does).
int LargestFittingCorrespondences(
    const HardwareProfile& profile,
    neuropnp::SynapseLayout layout = neuropnp::SynapseLayout::kPaperDense);

// How many independent networks of size N fit on one chip together, each on cores of its own
// (cores are not shared between networks, as between groups); 0 when one does not fit.
int ProblemsPerChip(const neuropnp::Topology& topology, const HardwareProfile& profile);
int ProblemsPerChip(int correspondences, const HardwareProfile& profile,
                    neuropnp::SynapseLayout layout = neuropnp::SynapseLayout::kPaperDense);

}  // namespace neuropose::backends::loihi2
