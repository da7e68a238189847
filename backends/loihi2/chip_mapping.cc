#include "backends/loihi2/chip_mapping.h"

#include <algorithm>
#include <cstdlib>
#include <limits>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "neuropnp/network.h"

namespace neuropose::backends::loihi2 {
namespace {

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

absl::Status Exhausted(int correspondences, const std::string& what) {
  return absl::ResourceExhaustedError(
      absl::StrCat("NeuroPnP with N = ", correspondences, " does not fit one chip: ", what));
}

absl::Status CheckLimits(int correspondences, const HardwareProfile& profile, int lanes) {
  const ChipLimits& chip = profile.chip;
  if (correspondences < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("a NeuroPnP network needs N >= 1 correspondences, got ", correspondences));
  }
  if (lanes < 1) {
    return absl::InvalidArgumentError(absl::StrCat("hypothesis lanes must be >= 1, got ", lanes));
  }
  if (chip.cores_per_chip < 1 || chip.neurons_per_core < 1 || chip.synapses_per_core < 1 ||
      chip.fan_in_per_neuron < 1 || chip.cores_per_tile < 1 || chip.mesh_width_tiles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("profile ", profile.name, " has a chip limit below 1"));
  }
  return absl::OkStatus();
}

std::string ForLanes(int lanes) {
  return lanes > 1 ? absl::StrCat(" for ", lanes, " hypothesis lanes") : "";
}

// The chip-level neuron check, done on the count alone so that a huge N is refused before
// anything is built.
absl::Status CheckNeurons(int correspondences, int64_t neurons, const HardwareProfile& profile,
                          int lanes) {
  if (neurons * lanes > profile.chip.neurons_per_chip) {
    return Exhausted(correspondences,
                     absl::StrCat("needs ", neurons * lanes, " neurons", ForLanes(lanes),
                                  ", the chip has ", profile.chip.neurons_per_chip));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ChipMapping> MapNeuroPnP(int correspondences, const HardwareProfile& profile,
                                        neuropnp::SynapseLayout layout, int lanes) {
  RETURN_IF_ERROR(CheckLimits(correspondences, profile, lanes));
  const neuropnp::Verification verification = neuropnp::Verification::kAlgebraic;
  const int64_t neurons = neuropnp::Topology::NeuronCount(correspondences, layout, verification);
  RETURN_IF_ERROR(CheckNeurons(correspondences, neurons, profile, lanes));
  return MapNeuroPnP(neuropnp::Topology(correspondences, layout, verification), profile, lanes);
}

namespace {

// Every neuron's fan-in (senders) and synapse memory (every weight slice), and the mapping's
// synapse count and largest fan-out.
struct Synapses {
  std::vector<int> fan_in;
  std::vector<int> stored;
};
Synapses CountSynapses(const neuropnp::Topology& layout, const HardwareProfile& profile,
                       ChipMapping& mapping) {
  const int total = layout.neurons();
  Synapses in{std::vector<int>(static_cast<size_t>(total), 0),
              std::vector<int>(static_cast<size_t>(total), 0)};
  for (int s = 0; s < total; ++s) {
    int fan_out = 0;
    layout.ForEachTarget(s, [&](int t, bool data) {
      const int synapses = data ? profile.datapath.weight_slices : 1;
      ++in.fan_in[static_cast<size_t>(t)];
      in.stored[static_cast<size_t>(t)] += synapses;
      fan_out += synapses;
    });
    mapping.synapses += int64_t{fan_out} * mapping.lanes;
    if (fan_out > mapping.max_fan_out) {
      mapping.max_fan_out = fan_out;
      mapping.max_fan_out_neuron = layout.NeuronName(s);
    }
  }
  return in;
}

// Greedy first fit, a fresh core for each group, the lanes one after the other: fills
// mapping.per_core and returns each neuron's core (lane-major).
absl::StatusOr<std::vector<int>> PlaceNeurons(const neuropnp::Topology& layout,
                                              const ChipLimits& chip, const Synapses& in,
                                              ChipMapping& mapping) {
  const int total = layout.neurons();
  const int lanes = mapping.lanes;
  std::vector<int> core_of(static_cast<size_t>(total) * lanes, 0);
  for (int lane = 0; lane < lanes; ++lane) {
    for (const neuropnp::NeuronGroup& group : layout.groups()) {
      bool open = false;
      for (int i = group.begin; i < group.end(); ++i) {
        const int f = in.fan_in[static_cast<size_t>(i)];
        if (f > mapping.max_fan_in) {
          mapping.max_fan_in = f;
          mapping.max_fan_in_neuron = layout.NeuronName(i);
        }
        if (f > chip.fan_in_per_neuron) {
          return Exhausted(mapping.correspondences,
                           absl::StrCat("fan-in of ", layout.NeuronName(i), " is ", f, " > limit ",
                                        chip.fan_in_per_neuron, " (chip.fan_in_per_neuron)"));
        }
        const int w = in.stored[static_cast<size_t>(i)];
        if (w > chip.synapses_per_core) {
          return Exhausted(mapping.correspondences,
                           absl::StrCat(layout.NeuronName(i), " needs ", w,
                                        " synapses, more than a core stores (",
                                        chip.synapses_per_core, ", chip.synapses_per_core)"));
        }
        if (!open || mapping.per_core.back().neurons == chip.neurons_per_core ||
            mapping.per_core.back().synapses + w > chip.synapses_per_core) {
          CoreLoad core;
          core.core = static_cast<int>(mapping.per_core.size());
          core.layer = lanes > 1 ? absl::StrCat("lane ", lane, " ", group.name) : group.name;
          core.tile = core.core / chip.cores_per_tile;
          core.tile_x = core.tile % chip.mesh_width_tiles;
          core.tile_y = core.tile / chip.mesh_width_tiles;
          mapping.per_core.push_back(std::move(core));
          open = true;
        }
        CoreLoad& core = mapping.per_core.back();
        ++core.neurons;
        core.synapses += w;
        core.max_fan_in = std::max(core.max_fan_in, f);
        core_of[static_cast<size_t>(lane) * total + i] = core.core;
      }
    }
  }
  mapping.cores = static_cast<int>(mapping.per_core.size());
  return core_of;
}

// Tiles, the mesh they span and the busiest core's shares, once every core is placed.
void SummarizeCores(const ChipLimits& chip, ChipMapping& mapping) {
  mapping.tiles = CeilDiv(mapping.cores, chip.cores_per_tile);
  mapping.mesh_columns = std::min(mapping.tiles, chip.mesh_width_tiles);
  mapping.mesh_rows = CeilDiv(mapping.tiles, chip.mesh_width_tiles);
  for (const CoreLoad& core : mapping.per_core) {
    mapping.busiest_neuron_share =
        std::max(mapping.busiest_neuron_share, static_cast<double>(core.neurons) / mapping.neurons);
    mapping.busiest_synapse_share =
        std::max(mapping.busiest_synapse_share,
                 static_cast<double>(core.synapses) / static_cast<double>(mapping.synapses));
  }
}

// Routing: one message per destination core; each travels the Manhattan path between tiles.
void RouteSpikes(const neuropnp::Topology& layout, const std::vector<int>& core_of,
                 ChipMapping& mapping) {
  const int total = layout.neurons();
  int64_t senders = 0, messages = 0, hops_x = 0, hops_y = 0;
  std::vector<int> destinations;
  for (int64_t s = 0; s < int64_t{total} * mapping.lanes; ++s) {
    destinations.clear();
    const int64_t base = s - s % total;  // the lane's first neuron
    layout.ForEachTarget(static_cast<int>(s % total), [&](int t, bool) {
      destinations.push_back(core_of[static_cast<size_t>(base + t)]);
    });
    if (destinations.empty()) continue;
    std::sort(destinations.begin(), destinations.end());
    destinations.erase(std::unique(destinations.begin(), destinations.end()), destinations.end());
    const CoreLoad& from = mapping.per_core[static_cast<size_t>(core_of[static_cast<size_t>(s)])];
    ++senders;
    for (int c : destinations) {
      const CoreLoad& to = mapping.per_core[static_cast<size_t>(c)];
      ++messages;
      hops_x += std::abs(to.tile_x - from.tile_x);
      hops_y += std::abs(to.tile_y - from.tile_y);
    }
  }
  if (senders > 0) {
    mapping.messages_per_spike = static_cast<double>(messages) / static_cast<double>(senders);
    mapping.hops_east_west_per_spike = static_cast<double>(hops_x) / static_cast<double>(senders);
    mapping.hops_north_south_per_spike = static_cast<double>(hops_y) / static_cast<double>(senders);
  }
}

}  // namespace

absl::StatusOr<ChipMapping> MapNeuroPnP(const neuropnp::Topology& layout,
                                        const HardwareProfile& profile, int lanes) {
  const int correspondences = layout.correspondences();
  RETURN_IF_ERROR(CheckLimits(correspondences, profile, lanes));
  RETURN_IF_ERROR(CheckNeurons(correspondences, layout.neurons(), profile, lanes));
  const ChipLimits& chip = profile.chip;
  ChipMapping mapping;
  mapping.profile = profile.name;
  mapping.correspondences = correspondences;
  mapping.lanes = lanes;
  mapping.neurons = layout.neurons() * lanes;

  const Synapses in = CountSynapses(layout, profile, mapping);
  ASSIGN_OR_RETURN(const std::vector<int> core_of, PlaceNeurons(layout, chip, in, mapping));
  if (mapping.cores > chip.cores_per_chip) {
    return Exhausted(correspondences, absl::StrCat("needs ", mapping.cores, " cores",
                                                   ForLanes(lanes), ", the chip has ",
                                                   chip.cores_per_chip, " (chip.cores_per_chip)"));
  }
  if (mapping.synapses > chip.synapses_per_chip) {
    return Exhausted(
        correspondences,
        absl::StrCat("needs ", mapping.synapses, " synapses", ForLanes(lanes), ", the chip has ",
                     chip.synapses_per_chip, " (chip.synapses_per_chip)"));
  }
  SummarizeCores(chip, mapping);
  RouteSpikes(layout, core_of, mapping);
  return mapping;
}

int LargestFittingCorrespondences(const HardwareProfile& profile, neuropnp::SynapseLayout layout) {
  auto fits = [&](int n) { return MapNeuroPnP(n, profile, layout).ok(); };
  if (!fits(1)) return 0;
  // Fitting is monotone in N (chip_mapping.h), so gallop up to the first failure, then bisect.
  // N is capped where the neurons alone exceed the chip.
  const int64_t cap64 =
      (int64_t{profile.chip.neurons_per_chip} - neuropnp::Topology::kFixedNeurons) /
      neuropnp::Topology::PerCorrespondenceNeurons(layout, neuropnp::Verification::kAlgebraic);
  const int cap = static_cast<int>(std::min<int64_t>(cap64, std::numeric_limits<int>::max() / 2));
  int lo = 1;  // fits
  int hi = 0;  // the first size found not to fit; 0 while none is known
  while (hi == 0) {
    const int next = std::min(2 * lo, cap);
    if (next <= lo) return lo;
    if (fits(next)) {
      lo = next;
    } else {
      hi = next;
    }
  }
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    (fits(mid) ? lo : hi) = mid;
  }
  return lo;
}

namespace {

int ProblemsPerChip(const absl::StatusOr<ChipMapping>& mapping, const HardwareProfile& profile) {
  if (!mapping.ok()) return 0;
  const ChipLimits& chip = profile.chip;
  const int64_t by_cores = chip.cores_per_chip / mapping->cores;
  const int64_t by_neurons = chip.neurons_per_chip / mapping->neurons;
  const int64_t by_synapses = chip.synapses_per_chip / mapping->synapses;
  return static_cast<int>(std::min({by_cores, by_neurons, by_synapses}));
}

}  // namespace

int ProblemsPerChip(int correspondences, const HardwareProfile& profile,
                    neuropnp::SynapseLayout layout) {
  return ProblemsPerChip(MapNeuroPnP(correspondences, profile, layout), profile);
}

int ProblemsPerChip(const neuropnp::Topology& topology, const HardwareProfile& profile) {
  return ProblemsPerChip(MapNeuroPnP(topology, profile), profile);
}

// Lanes place like independent networks: cores, neurons and synapses all scale with the lanes
// and tile boundaries do not enter the limits, so exactly ProblemsPerChip fit.
int MaxHypothesisLanes(int correspondences, const HardwareProfile& profile,
                       neuropnp::SynapseLayout layout) {
  return ProblemsPerChip(correspondences, profile, layout);
}

int MaxHypothesisLanes(const neuropnp::Topology& topology, const HardwareProfile& profile) {
  return ProblemsPerChip(topology, profile);
}

}  // namespace neuropose::backends::loihi2
