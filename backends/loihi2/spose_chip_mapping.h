// SPose on Loihi 2 chips: what the network needs (neurons, synapses, cores, chips), placed
// layer by layer under the profile's limits, and a ChipMapping the energy model can price.
//
// Placement, per neuron population of spose::Populations (each convolution's IAF neurons; the
// stem's max pooling as OR neurons of fan-in 9; an IAND block's gate neurons of fan-in 2; the
// heads' integrators of fan-in h·w): each core holds up to min(neurons_per_core, synapses_per_core
// / fan-in) neurons of one population. Synapses are stored expanded (every kernel weight once per
// output neuron: no weight sharing is assumed, the conservative reading of the profile's synaptic
// memory). A convolution fed by an ADD block receives both of the block's populations, so its
// fan-in is twice in_channels · kernel². Populations are chained with one-step synaptic delays and
// the shortcuts delay-matched, so a stack of J frames takes J + depth - 1 time steps, depth the
// longest chain of populations.
// Routing (for the energy model), estimated: a neuron's spike reaches the consumer neurons of
// `kernel` rows of the consumer's map, one message per core they occupy; hops are the Manhattan
// distance between the populations' middle cores. Cores past one chip continue the tile
// numbering, so inter-chip links are priced as on-chip hops (not modeled).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/hardware_profile.h"
#include "spose/network.h"

namespace neuropose::backends::loihi2 {

struct SPosePopulation {
  std::string name;
  int64_t neurons = 0;
  int fan_in = 0;
  int64_t synapses = 0;  // neurons · fan_in
  int cores = 0;
};

struct SPoseChipReport {
  std::string profile;
  int64_t neurons = 0;         // every population, heads included
  int64_t synapses = 0;        // expanded
  int64_t unique_weights = 0;  // the network's weights, each shared kernel counted once
  int cores = 0;
  int chips = 0;  // chips needed: the most of cores, neurons and synapses over a chip's limits
  int depth = 0;  // populations on the longest path
  std::vector<SPosePopulation> populations;
  // Empty when the network fits one chip; else each limit broken and by how much.
  std::vector<std::string> limits_broken;
  ChipMapping mapping;  // the cores as placed (may span chips), for ModelCost
  bool fits_one_chip() const { return limits_broken.empty(); }
};

// INVALID_ARGUMENT for an invalid network or a profile with a limit below 1. A network too big
// for one chip is not an error: the report says what it needs.
absl::StatusOr<SPoseChipReport> MapSPose(const spose::SPoseNetwork& network,
                                         const HardwareProfile& profile);

}  // namespace neuropose::backends::loihi2
