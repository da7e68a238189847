#include "backends/loihi2/chip_mapping.h"

#include <algorithm>
#include <cstdlib>
#include <limits>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "neuropnp/network.h"

namespace neuropose::backends::loihi2 {
namespace {

constexpr int kPoseParameters = 12;

// Neuron indices, group after group in placement order.
struct Layout {
  Layout(int correspondences, SynapseLayout synapse_layout)
      : n(correspondences),
        factored(synapse_layout == SynapseLayout::kFactored),
        per_correspondence(factored ? neuropnp::kFactoredRelayNeurons : kPoseParameters),
        theta(n),
        gated(theta + kPoseParameters),
        lambda(gated + per_correspondence * n),
        rows(lambda + 1),
        residuals(rows + 2 * n),
        counter(residuals + n),
        chi(counter + 1),
        total(chi + 1) {}

  struct Group {
    const char* name;
    int begin, end;
  };
  std::vector<Group> Groups() const {
    return {{"sampling", 0, theta},
            {"theta", theta, gated},
            {factored ? "relays" : "theta'", gated, lambda},
            {"lambda", lambda, rows},
            {"verification rows", rows, residuals},
            {"residuals", residuals, counter},
            {"inlier counter", counter, chi},
            {"chi", chi, total}};
  }

  std::string Name(int i) const {
    if (i < theta) return absl::StrCat("z[", i, "]");
    if (i < gated) return absl::StrCat("theta[", i - theta, "]");
    if (i < lambda) {
      const int k = i - gated;
      if (factored) {
        static constexpr const char* kRelay[] = {"s", "s", "s", "c", "c", "c", "t", "t", "t"};
        return absl::StrCat(kRelay[k % 9], "[", k / 9, ",", k % 3, "]");
      }
      return absl::StrCat("theta'[", k / kPoseParameters, ",", k % kPoseParameters, "]");
    }
    if (i == lambda) return "lambda";
    if (i < residuals) return absl::StrCat("row[", i - rows, "]");
    if (i < counter) return absl::StrCat("residual[", i - residuals, "]");
    if (i == counter) return "inlier counter";
    return "chi";
  }

  // Calls f(target, data) for every synapse out of neuron s (see chip_mapping.h); `data` marks
  // a synapse whose weight is data (X~, u, v, A_i, sigma'), carried by weight_slices groups.
  template <typename F>
  void ForEachTarget(int s, F&& f) const {
    if (factored && s < theta) {  // z_i gates the three s relays of correspondence i
      for (int a = 0; a < 3; ++a) f(gated + 9 * s + a, false);
      return;
    }
    if (factored && s < lambda) {
      ForEachFactoredTarget(s, f);
      return;
    }
    if (s < theta) {  // z_i opens theta'_{i,*}
      for (int d = 0; d < kPoseParameters; ++d) f(gated + kPoseParameters * s + d, false);
    } else if (s < gated) {  // theta_d -> theta'_{*,d}, lambda (Pi), rows (A_i)
      const int d = s - theta;
      for (int i = 0; i < n; ++i) f(gated + kPoseParameters * i + d, false);
      f(lambda, false);
      for (int r = 0; r < 2 * n; ++r) f(rows + r, true);
    } else if (s < lambda) {  // theta'_{i,e} -> every theta_d through sigma'
      for (int d = 0; d < kPoseParameters; ++d) f(theta + d, true);
    } else if (s == lambda) {  // Sigma'
      for (int d = 0; d < kPoseParameters; ++d) f(theta + d, false);
    } else if (s < residuals) {  // the two rows of correspondence i -> its residual
      f(residuals + (s - rows) / 2, false);
    } else if (s < counter) {
      f(counter, false);
    } else if (s == chi) {  // chi invokes and suppresses every layer
      for (int t = 0; t < chi; ++t) f(t, false);
    }
    // The inlier counter only drives the host, which polls it.
  }

  // The factored pose generation: theta_d feeds s[i, d / 4] of every i (weight X~), lambda and
  // the rows; s_a feeds the two c that use it, c the two t that use it (weights u, v, or the
  // exact +-1 of s_1 -> c_0, s_0 -> c_1, c_1 -> t_0, c_0 -> t_1), t_a the four theta of row a
  // (alpha X~).
  template <typename F>
  void ForEachFactoredTarget(int s, F&& f) const {
    if (s < gated) {
      const int d = s - theta;
      for (int i = 0; i < n; ++i) f(gated + 9 * i + d / 4, true);
      f(lambda, false);
      for (int r = 0; r < 2 * n; ++r) f(rows + r, true);
      return;
    }
    const int i = (s - gated) / 9, j = (s - gated) % 9, base = gated + 9 * i;
    if (j < 6) {  // s_a -> c_b, c_a -> t_b for b != a
      const int next = j < 3 ? 3 : 6, a = j % 3;
      for (int b = 0; b < 3; ++b) {
        if (b != a) f(base + next + b, a + b != 1);
      }
      return;
    }
    for (int c = 0; c < 4; ++c) f(theta + 4 * (j - 6) + c, true);
  }

  int n;
  bool factored;
  int per_correspondence;
  int theta, gated, lambda, rows, residuals, counter, chi, total;
};

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

absl::Status Exhausted(int correspondences, const std::string& what) {
  return absl::ResourceExhaustedError(
      absl::StrCat("NeuroPnP with N = ", correspondences, " does not fit one chip: ", what));
}

}  // namespace

absl::StatusOr<ChipMapping> MapNeuroPnP(int correspondences, const HardwareProfile& profile,
                                        SynapseLayout synapse_layout, int lanes) {
  const ChipLimits& chip = profile.chip;
  if (correspondences < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("a NeuroPnP network needs N >= 1 correspondences, got ", correspondences));
  }
  if (lanes < 1) {
    return absl::InvalidArgumentError(absl::StrCat("hypothesis lanes must be >= 1, got ", lanes));
  }
  const std::string for_lanes = lanes > 1 ? absl::StrCat(" for ", lanes, " hypothesis lanes") : "";
  if (chip.cores_per_chip < 1 || chip.neurons_per_core < 1 || chip.synapses_per_core < 1 ||
      chip.fan_in_per_neuron < 1 || chip.cores_per_tile < 1 || chip.mesh_width_tiles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("profile ", profile.name, " has a chip limit below 1"));
  }
  // Cheap chip-level check first, so that a huge N is refused before anything is allocated.
  const bool factored = synapse_layout == SynapseLayout::kFactored;
  const int64_t neurons64 = ((factored ? 13 : 16) * int64_t{correspondences} + 15) * lanes;
  if (neurons64 > chip.neurons_per_chip) {
    return Exhausted(correspondences, absl::StrCat("needs ", neurons64, " neurons", for_lanes,
                                                   ", the chip has ", chip.neurons_per_chip));
  }
  const Layout layout(correspondences, synapse_layout);
  const neuropnp::NeuronCounts counts = factored ? neuropnp::CountNeuronsFactored(correspondences)
                                                 : neuropnp::CountNeurons(correspondences);
  if (layout.total != counts.total()) {
    return absl::InternalError("chip mapping layout disagrees with neuropnp::CountNeurons");
  }

  ChipMapping mapping;
  mapping.profile = profile.name;
  mapping.correspondences = correspondences;
  mapping.lanes = lanes;
  mapping.neurons = layout.total * lanes;

  // Fan-in counts senders (input axons); synapse memory counts every weight slice.
  std::vector<int> fan_in(static_cast<size_t>(layout.total), 0);
  std::vector<int> synapses_in(static_cast<size_t>(layout.total), 0);
  for (int s = 0; s < layout.total; ++s) {
    int fan_out = 0;
    layout.ForEachTarget(s, [&](int t, bool data) {
      const int synapses = data ? profile.datapath.weight_slices : 1;
      ++fan_in[static_cast<size_t>(t)];
      synapses_in[static_cast<size_t>(t)] += synapses;
      fan_out += synapses;
    });
    mapping.synapses += int64_t{fan_out} * lanes;
    if (fan_out > mapping.max_fan_out) {
      mapping.max_fan_out = fan_out;
      mapping.max_fan_out_neuron = layout.Name(s);
    }
  }

  // Greedy first fit, a fresh core for each group; the lanes one after the other.
  std::vector<int> core_of(static_cast<size_t>(layout.total) * lanes, 0);
  for (int lane = 0; lane < lanes; ++lane) {
    for (const Layout::Group& group : layout.Groups()) {
      bool open = false;
      for (int i = group.begin; i < group.end; ++i) {
        const int f = fan_in[static_cast<size_t>(i)];
        if (f > mapping.max_fan_in) {
          mapping.max_fan_in = f;
          mapping.max_fan_in_neuron = layout.Name(i);
        }
        if (f > chip.fan_in_per_neuron) {
          return Exhausted(correspondences,
                           absl::StrCat("fan-in of ", layout.Name(i), " is ", f, " > limit ",
                                        chip.fan_in_per_neuron, " (chip.fan_in_per_neuron)"));
        }
        const int w = synapses_in[static_cast<size_t>(i)];
        if (w > chip.synapses_per_core) {
          return Exhausted(
              correspondences,
              absl::StrCat(layout.Name(i), " needs ", w, " synapses, more than a core stores (",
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
        core_of[static_cast<size_t>(lane) * layout.total + i] = core.core;
      }
    }
  }
  mapping.cores = static_cast<int>(mapping.per_core.size());
  if (mapping.cores > chip.cores_per_chip) {
    return Exhausted(correspondences,
                     absl::StrCat("needs ", mapping.cores, " cores", for_lanes, ", the chip has ",
                                  chip.cores_per_chip, " (chip.cores_per_chip)"));
  }
  if (mapping.synapses > chip.synapses_per_chip) {
    return Exhausted(
        correspondences,
        absl::StrCat("needs ", mapping.synapses, " synapses", for_lanes, ", the chip has ",
                     chip.synapses_per_chip, " (chip.synapses_per_chip)"));
  }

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

  // Routing: one message per destination core; each travels the Manhattan path between tiles.
  int64_t senders = 0, messages = 0, hops_x = 0, hops_y = 0;
  std::vector<int> destinations;
  for (int64_t s = 0; s < int64_t{layout.total} * lanes; ++s) {
    destinations.clear();
    const int64_t base = s - s % layout.total;  // the lane's first neuron
    layout.ForEachTarget(static_cast<int>(s % layout.total), [&](int t, bool) {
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
  return mapping;
}

int LargestFittingCorrespondences(const HardwareProfile& profile, SynapseLayout layout) {
  auto fits = [&](int n) { return MapNeuroPnP(n, profile, layout).ok(); };
  if (!fits(1)) return 0;
  // Fitting is monotone in N (chip_mapping.h), so gallop up to the first failure, then bisect.
  // N is capped where the neurons alone exceed the chip.
  const int64_t cap64 = (int64_t{profile.chip.neurons_per_chip} - 15) / 16;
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

int ProblemsPerChip(int correspondences, const HardwareProfile& profile, SynapseLayout layout) {
  absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(correspondences, profile, layout);
  if (!mapping.ok()) return 0;
  const ChipLimits& chip = profile.chip;
  const int64_t by_cores = chip.cores_per_chip / mapping->cores;
  const int64_t by_neurons = chip.neurons_per_chip / mapping->neurons;
  const int64_t by_synapses = chip.synapses_per_chip / mapping->synapses;
  return static_cast<int>(std::min({by_cores, by_neurons, by_synapses}));
}

int MaxHypothesisLanes(int correspondences, const HardwareProfile& profile, SynapseLayout layout) {
  // Lanes place like independent networks: cores, neurons and synapses all scale with the lanes
  // and tile boundaries do not enter the limits, so exactly ProblemsPerChip fit.
  return ProblemsPerChip(correspondences, profile, layout);
}

}  // namespace neuropose::backends::loihi2
