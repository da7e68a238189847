#include "backends/loihi2/energy_model.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <time.h>

#include "absl/strings/str_cat.h"

namespace neuropose::backends::loihi2 {
namespace {

constexpr double kPicoToUnit = 1e-12;
constexpr double kNanoToUnit = 1e-9;

// The mesh diameter (in tile hops) of `tiles` tiles laid row-major on a mesh `width` wide.
int MeshDiameter(int tiles, int width) {
  if (tiles <= 1 || width < 1) return 0;
  const int columns = std::min(tiles, width);
  const int rows = (tiles + width - 1) / width;
  return (columns - 1) + (rows - 1);
}

}  // namespace

double BarrierNs(const ChipMapping& mapping, const HardwareProfile& profile) {
  const EventCosts& costs = profile.costs;
  const int width = profile.chip.mesh_width_tiles;
  const int max_diameter = MeshDiameter(costs.barrier_max_tiles, width);
  if (max_diameter == 0) return costs.barrier_ns;
  const int diameter = (mapping.mesh_columns > 0 ? mapping.mesh_columns - 1 : 0) +
                       (mapping.mesh_rows > 0 ? mapping.mesh_rows - 1 : 0);
  return costs.barrier_ns +
         (costs.barrier_max_ns - costs.barrier_ns) * static_cast<double>(diameter) / max_diameter;
}

double SpikeEnergyPj(const ChipMapping& mapping, const HardwareProfile& profile) {
  const EventCosts& costs = profile.costs;
  return mapping.messages_per_spike * costs.spike_within_tile_pj +
         mapping.hops_east_west_per_spike * costs.hop_east_west_pj +
         mapping.hops_north_south_per_spike * costs.hop_north_south_pj;
}

cost::ChipFigures ModelCost(const cost::WorkCounts& work, const ChipMapping& mapping,
                            const HardwareProfile& profile) {
  const EventCosts& costs = profile.costs;
  const auto active = static_cast<double>(work.neuron_updates_active);
  const auto inactive = static_cast<double>(work.neuron_updates_inactive);
  const auto synops = static_cast<double>(work.synaptic_ops);
  const auto spikes = static_cast<double>(work.spikes);
  const auto steps = static_cast<double>(work.time_steps);

  const double neuron_ns =
      (active * costs.neuron_update_active_ns + inactive * costs.neuron_update_inactive_ns) *
      mapping.busiest_neuron_share;
  const double synapse_ns = synops * costs.synaptic_op_ns * mapping.busiest_synapse_share;
  const double barrier_ns = steps * BarrierNs(mapping, profile);

  cost::ChipFigures cost;
  cost.profile = profile.name;
  cost.time_steps = work.time_steps;
  cost.cores = mapping.cores;
  cost.barrier_time_s = barrier_ns * kNanoToUnit;
  cost.chip_time_s = (std::max(neuron_ns, synapse_ns) + barrier_ns) * kNanoToUnit;
  cost.dynamic_energy_j =
      (active * costs.neuron_update_active_pj + inactive * costs.neuron_update_inactive_pj +
       synops * costs.synaptic_op_pj + spikes * SpikeEnergyPj(mapping, profile)) *
      kPicoToUnit;
  cost.static_energy_j = costs.static_power_w * cost.chip_time_s;
  cost.dynamic_power_w = cost.chip_time_s > 0 ? cost.dynamic_energy_j / cost.chip_time_s : 0;
  cost.tile_hops = spikes * (mapping.hops_east_west_per_spike + mapping.hops_north_south_per_spike);
  return cost;
}

cost::ChipFigures ModelCost(std::span<const cost::WorkCounts> phases, const ChipMapping& mapping,
                            const HardwareProfile& profile) {
  cost::ChipFigures total;
  total.profile = profile.name;
  total.cores = mapping.cores;
  for (const cost::WorkCounts& phase : phases) {
    const cost::ChipFigures cost = ModelCost(phase, mapping, profile);
    total.chip_time_s += cost.chip_time_s;
    total.dynamic_energy_j += cost.dynamic_energy_j;
    total.static_energy_j += cost.static_energy_j;
    total.time_steps += cost.time_steps;
    total.barrier_time_s += cost.barrier_time_s;
    total.tile_hops += cost.tile_hops;
  }
  total.dynamic_power_w = total.chip_time_s > 0 ? total.dynamic_energy_j / total.chip_time_s : 0;
  return total;
}

}  // namespace neuropose::backends::loihi2
