#include "backends/loihi2/spose_chip_mapping.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/status_macros.h"

namespace neuropose::backends::loihi2 {
namespace {

// A population as placed, with where its spikes go.
struct Placed {
  SPosePopulation population;
  int per_core = 0;    // neurons per core
  int first_core = 0;  // its cores are [first_core, first_core + cores)
  struct Consumer {
    int population = 0;
    double reach = 0;  // consumer neurons one spike reaches, contiguous in the consumer's order
  };
  std::vector<Consumer> consumers;
};

class Placer {
 public:
  explicit Placer(const ChipLimits& chip) : chip_(chip) {}

  // Adds a population; returns its index.
  int Add(std::string name, int64_t neurons, int fan_in) {
    Placed& p = placed_.emplace_back();
    p.population.name = std::move(name);
    p.population.neurons = neurons;
    p.population.fan_in = fan_in;
    p.population.synapses = neurons * fan_in;
    if (fan_in > chip_.fan_in_per_neuron) {
      broken_.push_back(absl::StrCat("fan-in of ", p.population.name, " is ", fan_in, " > limit ",
                                     chip_.fan_in_per_neuron, " (chip.fan_in_per_neuron)"));
    }
    p.per_core = static_cast<int>(std::clamp<int64_t>(chip_.synapses_per_core / std::max(fan_in, 1),
                                                      1, chip_.neurons_per_core));
    p.population.cores = static_cast<int>((neurons + p.per_core - 1) / p.per_core);
    p.first_core = cores_;
    cores_ += p.population.cores;
    return static_cast<int>(placed_.size()) - 1;
  }
  void Connect(int from, int to, double reach) { placed_[from].consumers.push_back({to, reach}); }
  const Placed& at(int i) const { return placed_[static_cast<size_t>(i)]; }

  const std::vector<Placed>& placed() const { return placed_; }
  std::vector<std::string>& broken() { return broken_; }
  int cores() const { return cores_; }

 private:
  const ChipLimits& chip_;
  std::vector<Placed> placed_;
  std::vector<std::string> broken_;
  int cores_ = 0;
};

struct Tile {
  int x = 0, y = 0;
};
Tile TileOf(int core, const ChipLimits& chip) {
  const int tile = core / chip.cores_per_tile;
  return {tile % chip.mesh_width_tiles, tile / chip.mesh_width_tiles};
}

// Every population of the network (spose::Populations) placed and connected in execution order.
// Returns the depth in synaptic hops, input to heads.
int PlaceNetwork(const spose::SPoseNetwork& network, Placer& placer) {
  const spose::PopulationGraph graph = spose::Populations(network);
  for (const spose::Population& population : graph.populations) {
    const int index = placer.Add(population.name, population.neurons, population.fan_in);
    for (const spose::Population::Input& input : population.inputs) {
      placer.Connect(input.from, index, input.reach);
    }
  }
  return graph.depth;
}

// The per-core loads and the mapping's totals, shares and mesh, from the placed populations.
void FillCores(const Placer& placer, const ChipLimits& chip, SPoseChipReport& report) {
  ChipMapping& mapping = report.mapping;
  for (const Placed& p : placer.placed()) {
    report.populations.push_back(p.population);
    report.neurons += p.population.neurons;
    report.synapses += p.population.synapses;
    if (p.population.fan_in > mapping.max_fan_in) {
      mapping.max_fan_in = p.population.fan_in;
      mapping.max_fan_in_neuron = p.population.name;
    }
    int64_t left = p.population.neurons;
    for (int c = 0; c < p.population.cores; ++c) {
      CoreLoad core;
      core.core = p.first_core + c;
      core.layer = p.population.name;
      core.neurons = static_cast<int>(std::min<int64_t>(left, p.per_core));
      left -= core.neurons;
      core.synapses = int64_t{core.neurons} * p.population.fan_in;
      core.max_fan_in = p.population.fan_in;
      core.tile = core.core / chip.cores_per_tile;
      core.tile_x = core.tile % chip.mesh_width_tiles;
      core.tile_y = core.tile / chip.mesh_width_tiles;
      mapping.busiest_neuron_share =
          std::max(mapping.busiest_neuron_share, static_cast<double>(core.neurons));
      mapping.busiest_synapse_share =
          std::max(mapping.busiest_synapse_share, static_cast<double>(core.synapses));
      mapping.per_core.push_back(std::move(core));
    }
  }
  mapping.cores = report.cores;
  mapping.neurons = static_cast<int>(std::min<int64_t>(report.neurons, INT32_MAX));
  mapping.synapses = report.synapses;
  mapping.busiest_neuron_share /= static_cast<double>(std::max<int64_t>(report.neurons, 1));
  mapping.busiest_synapse_share /= static_cast<double>(std::max<int64_t>(report.synapses, 1));
  mapping.tiles = (mapping.cores + chip.cores_per_tile - 1) / chip.cores_per_tile;
  mapping.mesh_columns = std::min(mapping.tiles, chip.mesh_width_tiles);
  mapping.mesh_rows = (mapping.tiles + chip.mesh_width_tiles - 1) / chip.mesh_width_tiles;
}

// Routing of an average spiking neuron (weighted by population size).
void RouteSpikes(const Placer& placer, const ChipLimits& chip, ChipMapping& mapping) {
  double senders = 0, messages = 0, hops_x = 0, hops_y = 0;
  for (const Placed& p : placer.placed()) {
    if (p.consumers.empty()) continue;
    const Tile from = TileOf(p.first_core + p.population.cores / 2, chip);
    double m = 0, hx = 0, hy = 0;
    for (const Placed::Consumer& c : p.consumers) {
      const Placed& to = placer.at(c.population);
      const double cores =
          std::min<double>(to.population.cores, 1 + (std::max(c.reach, 1.0) - 1) / to.per_core);
      const Tile at = TileOf(to.first_core + to.population.cores / 2, chip);
      m += cores;
      hx += cores * std::abs(at.x - from.x);
      hy += cores * std::abs(at.y - from.y);
    }
    const double n = static_cast<double>(p.population.neurons);
    senders += n;
    messages += n * m;
    hops_x += n * hx;
    hops_y += n * hy;
  }
  if (senders > 0) {
    mapping.messages_per_spike = messages / senders;
    mapping.hops_east_west_per_spike = hops_x / senders;
    mapping.hops_north_south_per_spike = hops_y / senders;
  }
}

// Chips needed, and each chip-level limit broken with its ratio (after the placer's own).
void CountChips(const ChipLimits& chip, std::vector<std::string> broken, SPoseChipReport& report) {
  const auto chips_for = [](double need, double have) {
    return static_cast<int>(std::ceil(need / have));
  };
  report.chips = std::max({chips_for(report.cores, chip.cores_per_chip),
                           chips_for(static_cast<double>(report.neurons), chip.neurons_per_chip),
                           chips_for(static_cast<double>(report.synapses),
                                     static_cast<double>(chip.synapses_per_chip))});
  if (report.cores > chip.cores_per_chip) {
    broken.push_back(absl::StrFormat("needs %d cores, a chip has %d (chip.cores_per_chip): %.2fx",
                                     report.cores, chip.cores_per_chip,
                                     static_cast<double>(report.cores) / chip.cores_per_chip));
  }
  if (report.neurons > chip.neurons_per_chip) {
    broken.push_back(absl::StrFormat(
        "needs %d neurons, a chip has %d (chip.neurons_per_chip): %.2fx", report.neurons,
        chip.neurons_per_chip, static_cast<double>(report.neurons) / chip.neurons_per_chip));
  }
  if (report.synapses > chip.synapses_per_chip) {
    broken.push_back(absl::StrFormat(
        "needs %d synapses, a chip has %d (chip.synapses_per_chip): %.2fx", report.synapses,
        chip.synapses_per_chip,
        static_cast<double>(report.synapses) / static_cast<double>(chip.synapses_per_chip)));
  }
  report.limits_broken = std::move(broken);
}

}  // namespace

absl::StatusOr<SPoseChipReport> MapSPose(const spose::SPoseNetwork& network,
                                         const HardwareProfile& profile) {
  const ChipLimits& chip = profile.chip;
  if (chip.cores_per_chip < 1 || chip.neurons_per_core < 1 || chip.synapses_per_core < 1 ||
      chip.fan_in_per_neuron < 1 || chip.cores_per_tile < 1 || chip.mesh_width_tiles < 1 ||
      chip.neurons_per_chip < 1 || chip.synapses_per_chip < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("profile ", profile.name, " has a chip limit below 1"));
  }
  RETURN_IF_ERROR(spose::ValidateNetwork(network));
  Placer placer(chip);
  SPoseChipReport report;
  report.profile = profile.name;
  report.depth = PlaceNetwork(network, placer);
  report.cores = placer.cores();
  report.unique_weights = spose::SizeOf(network).parameters;
  report.mapping.profile = profile.name;
  FillCores(placer, chip, report);
  RouteSpikes(placer, chip, report.mapping);
  CountChips(chip, std::move(placer.broken()), report);
  return report;
}

}  // namespace neuropose::backends::loihi2
