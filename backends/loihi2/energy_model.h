// Time and energy of NeuroPnP's work on a Loihi 2 chip (modeled), and of the host CPU
// (measured with RAPL where readable, else modeled).
//
// Chip model, from the work counts (cost::WorkCounts), the mapping and the profile's per-event
// costs (all constants in profiles/loihi2.json, each with its source):
//   per step    t = max(t_neurons, t_synapses) + t_barrier
//     t_neurons  = (active * neuron_update_active_ns + inactive * neuron_update_inactive_ns)
//                  * busiest_neuron_share          -- the busiest core's share of the updates
//     t_synapses = synaptic_ops * synaptic_op_ns * busiest_synapse_share
//     t_barrier  = barrier_ns + (barrier_max_ns - barrier_ns) * D / D_max, D the mesh diameter
//                  (columns - 1 + rows - 1) of the tiles used and D_max that of barrier_max_tiles
//   energy      E = active * neuron_update_active_pj + inactive * neuron_update_inactive_pj
//                 + synaptic_ops * synaptic_op_pj
//                 + spikes * (messages_per_spike * spike_within_tile_pj
//                             + hops_east_west_per_spike * hop_east_west_pj
//                             + hops_north_south_per_spike * hop_north_south_pj)
//   static      E_static = static_power_w * time;  dynamic power = E / time.
// Approximations, stated:
//   - The counts do not say which core did the work, so each core is assumed to do a share of it
//     proportional to what it holds (neurons for updates, synapses for synaptic ops), and the
//     busiest core sets the pace. Every core services all its neurons each step, so this is
//     exact for updates when activity is uniform. Synaptic ops concentrate on theta's core in
//     pose generation: at N = 15 with 6 gates open it receives 82% of a gradient step's ops but
//     holds 68% of the synapses, so the model underestimates such steps by up to ~17%.
//   - For counts that aggregate several steps, the max is taken over the totals, which equals the
//     sum over steps of the per-step max when the same term dominates every step (a lower bound
//     otherwise). Price phases of different character separately (the span overload) to keep it
//     exact per phase.
//   - A spike is priced as the mapping's average sending neuron: the counts do not say who fired.
//     Hop latency is not modeled (it overlaps the cores' work within the step).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/hardware_profile.h"
#include "cost/figures.h"
#include "cost/work_counts.h"

namespace neuropose::backends::loihi2 {

// The barrier of one time step for a mapping, in ns.
double BarrierNs(const ChipMapping& mapping, const HardwareProfile& profile);

// The dynamic energy of one average spike of a mapping (messages and hops), in pJ.
double SpikeEnergyPj(const ChipMapping& mapping, const HardwareProfile& profile);

// The chip figures of `work` on `mapping`: time steps, cores, time, energy, power and their
// breakdown. What the counts do not say (lanes, packing, overflow counts) is the caller's to add.
cost::ChipFigures ModelCost(const cost::WorkCounts& work, const ChipMapping& mapping,
                            const HardwareProfile& profile);

// The sum of the phases' costs, each priced on its own (see the approximations above).
cost::ChipFigures ModelCost(std::span<const cost::WorkCounts> phases, const ChipMapping& mapping,
                            const HardwareProfile& profile);

}  // namespace neuropose::backends::loihi2
