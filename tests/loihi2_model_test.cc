#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/energy_model.h"
#include "backends/loihi2/hardware_profile.h"
#include "backends/loihi2/loihi2_options.h"
#include "neuropnp/network.h"

namespace neuropose::backends::loihi2 {
namespace {

using Json = nlohmann::json;
// Whether `text` contains `fragment` (gmock is not linked).
testing::AssertionResult Contains(const std::string& text, const std::string& fragment) {
  if (text.find(fragment) != std::string::npos) return testing::AssertionSuccess();
  return testing::AssertionFailure() << "\"" << text << "\" lacks \"" << fragment << "\"";
}

Json EmbeddedJson() { return Json::parse(EmbeddedLoihi2ProfileJson()); }

// Counts the constants {value, unit, source} of a profile, failing on any number outside one.
int CountConstants(const Json& node, const std::string& path) {
  if (node.is_number()) {
    ADD_FAILURE() << path << " is a bare number";
    return 0;
  }
  if (!node.is_object()) return 0;
  if (node.contains("value")) {
    EXPECT_TRUE(node["value"].is_number()) << path;
    EXPECT_TRUE(node.contains("unit") && node["unit"].is_string() &&
                !node["unit"].get<std::string>().empty())
        << path;
    EXPECT_TRUE(node.contains("source") && node["source"].is_string() &&
                node["source"].get<std::string>().size() > 10)
        << path << " has no real source";
    return 1;
  }
  int count = 0;
  for (const auto& [key, child] : node.items()) count += CountConstants(child, path + "." + key);
  return count;
}

// The mapping figures below are the paper's, one 8-bit synapse group per weight.
HardwareProfile OneSliceProfile() {
  HardwareProfile profile = DefaultLoihi2Profile();
  profile.datapath.weight_slices = 1;
  return profile;
}

TEST(HardwareProfileTest, DefaultProfileParsesWithThePublishedFigures) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  EXPECT_EQ(profile.name, "loihi2-davies2018");
  EXPECT_EQ(profile.datapath.weight_bits, 8);
  EXPECT_EQ(profile.datapath.state_bits, 24);
  EXPECT_EQ(profile.datapath.spike_payload_bits, 24);
  EXPECT_EQ(profile.datapath.alpha_exp, 10);
  EXPECT_EQ(profile.datapath.beta_exp, 8);
  EXPECT_EQ(profile.datapath.step_mantissa_bits, 8);
  EXPECT_EQ(profile.datapath.weight_slices, 2);
  EXPECT_EQ(profile.chip.cores_per_chip, 120);
  EXPECT_EQ(profile.chip.physical_cores_per_chip, 128);
  EXPECT_EQ(profile.chip.neurons_per_core, 8192);
  EXPECT_EQ(profile.chip.neurons_per_chip, 1000000);
  EXPECT_EQ(profile.chip.synapses_per_chip, 120000000);
  EXPECT_DOUBLE_EQ(profile.costs.synaptic_op_pj, 23.6);
  EXPECT_DOUBLE_EQ(profile.costs.synaptic_op_ns, 3.5);
  EXPECT_DOUBLE_EQ(profile.costs.neuron_update_active_pj, 81);
  EXPECT_DOUBLE_EQ(profile.costs.neuron_update_inactive_pj, 52);
  EXPECT_DOUBLE_EQ(profile.costs.neuron_update_active_ns, 8.4);
  EXPECT_DOUBLE_EQ(profile.costs.neuron_update_inactive_ns, 5.3);
  EXPECT_DOUBLE_EQ(profile.costs.spike_within_tile_pj, 1.7);
  EXPECT_DOUBLE_EQ(profile.costs.hop_east_west_pj, 3.0);
  EXPECT_DOUBLE_EQ(profile.costs.hop_north_south_pj, 4.0);
  EXPECT_DOUBLE_EQ(profile.costs.barrier_ns, 113);
  EXPECT_DOUBLE_EQ(profile.costs.barrier_max_ns, 465);
  EXPECT_DOUBLE_EQ(profile.costs.static_power_w, 0.232);
  EXPECT_GT(profile.host_cpu.power_per_core_w, 0);
}

TEST(HardwareProfileTest, EveryConstantHasASourceAndIsRead) {
  const int constants = CountConstants(EmbeddedJson(), "");
  EXPECT_GT(constants, 30);
  // One sources line per constant read: no constant of the file goes unused.
  const std::string& sources = DefaultLoihi2Profile().sources;
  int lines = 0;
  for (char c : sources) lines += c == '\n';
  EXPECT_EQ(lines, constants);
  EXPECT_TRUE(Contains(sources, "costs.synaptic_op_pj = 23.6 pJ: Davies et al."));
  EXPECT_TRUE(Contains(sources, "chip.fan_in_per_neuron = 4096 synapses: assumption"));
}

TEST(HardwareProfileTest, PaperOptionsAreTheLoihiSettings) {
  const neuropnp::NeuroPnPOptions options = Loihi2PaperOptions();
  EXPECT_DOUBLE_EQ(options.norm, 10);
  EXPECT_EQ(options.inverse_iterations, 10);
  EXPECT_EQ(options.gradient_steps, 50);
  EXPECT_EQ(options.hypotheses, 100);
  EXPECT_DOUBLE_EQ(options.alpha, 0.005);
  EXPECT_DOUBLE_EQ(options.beta, 0.1);
  EXPECT_DOUBLE_EQ(options.expected_sample_size, 6);
  EXPECT_FALSE(options.halt_on_convergence);
  EXPECT_EQ(DefaultLoihi2Profile().neuropnp.correspondences, 15);
}

void ExpectInvalid(const Json& profile, const std::string& fragment) {
  const absl::StatusOr<HardwareProfile> parsed = ParseHardwareProfile(profile.dump());
  ASSERT_FALSE(parsed.ok()) << fragment;
  EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(std::string(parsed.status().message()), fragment));
}

TEST(HardwareProfileTest, MalformedProfilesNameTheField) {
  Json missing = EmbeddedJson();
  missing["chip"].erase("fan_in_per_neuron");
  ExpectInvalid(missing, "chip.fan_in_per_neuron: missing");

  Json unsourced = EmbeddedJson();
  unsourced["costs"]["synaptic_op_pj"]["source"] = "";
  ExpectInvalid(unsourced, "costs.synaptic_op_pj: has no source");

  Json bare = EmbeddedJson();
  bare["costs"]["barrier_ns"] = 113;
  ExpectInvalid(bare, "costs.barrier_ns: is a bare number");

  Json fractional = EmbeddedJson();
  fractional["chip"]["neurons_per_core"]["value"] = 8192.5;
  ExpectInvalid(fractional, "chip.neurons_per_core: must be an integer");

  Json negative = EmbeddedJson();
  negative["costs"]["static_power_w"]["value"] = -1;
  ExpectInvalid(negative, "costs.static_power_w");

  Json no_section = EmbeddedJson();
  no_section.erase("host_cpu");
  ExpectInvalid(no_section, "host_cpu: missing section");

  const absl::StatusOr<HardwareProfile> garbage = ParseHardwareProfile("{ not json");
  EXPECT_EQ(garbage.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ChipMappingTest, PaperNetworkMapsOntoEightCores) {
  const int n = 15;
  const absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(n, OneSliceProfile());
  ASSERT_TRUE(mapping.ok()) << mapping.status();
  EXPECT_EQ(mapping->neurons, 16 * n + 15);
  // 12N + 144N + 24 + 12N + 24N + 2N + N, plus chi's 16N + 14.
  EXPECT_EQ(mapping->synapses, 211 * n + 38);
  ASSERT_EQ(mapping->cores, 8);  // one per group
  const std::vector<std::string> layers = {
      "sampling",          "theta",     "theta'",         "lambda",
      "verification rows", "residuals", "inlier counter", "chi"};
  const std::vector<int> neurons = {n, 12, 12 * n, 1, 2 * n, n, 1, 1};
  const std::vector<int64_t> synapses = {n, 12 * (12 * n + 2), 36 * n, 13, 26 * n, 3 * n, n + 1, 0};
  for (int c = 0; c < 8; ++c) {
    const CoreLoad& core = mapping->per_core[static_cast<size_t>(c)];
    EXPECT_EQ(core.layer, layers[static_cast<size_t>(c)]);
    EXPECT_EQ(core.neurons, neurons[static_cast<size_t>(c)]) << core.layer;
    EXPECT_EQ(core.synapses, synapses[static_cast<size_t>(c)]) << core.layer;
    EXPECT_EQ(core.tile, c / 4);
  }
  EXPECT_EQ(mapping->max_fan_in, 12 * n + 2);
  EXPECT_EQ(mapping->max_fan_in_neuron, "theta[0]");
  EXPECT_EQ(mapping->max_fan_out, 16 * n + 14);
  EXPECT_EQ(mapping->max_fan_out_neuron, "chi");
  EXPECT_EQ(mapping->tiles, 2);
  EXPECT_EQ(mapping->mesh_columns, 2);
  EXPECT_EQ(mapping->mesh_rows, 1);
  EXPECT_DOUBLE_EQ(mapping->busiest_neuron_share, 180.0 / 255);
  EXPECT_DOUBLE_EQ(mapping->busiest_synapse_share, 2184.0 / 3203);
  // 254 senders (all but the counter). Messages: z 15, theta 12 x 3 cores, theta' 180, lambda 1,
  // rows 30, residuals 15, chi 7 cores. East-west hops: theta -> rows (tile 1) 12, chi (tile 1)
  // -> the four cores of tile 0.
  EXPECT_DOUBLE_EQ(mapping->messages_per_spike, 284.0 / 254);
  EXPECT_DOUBLE_EQ(mapping->hops_east_west_per_spike, 16.0 / 254);
  EXPECT_DOUBLE_EQ(mapping->hops_north_south_per_spike, 0);

  // The default profile's two weight slices store sigma' (144N) and A_i (24N) twice: the same
  // cores, fan-ins (senders) and routing, more synapse memory.
  const absl::StatusOr<ChipMapping> sliced = MapNeuroPnP(n, DefaultLoihi2Profile());
  ASSERT_TRUE(sliced.ok()) << sliced.status();
  EXPECT_EQ(sliced->synapses, 379 * n + 38);
  EXPECT_EQ(sliced->cores, 8);
  EXPECT_EQ(sliced->max_fan_in, 12 * n + 2);
  EXPECT_EQ(sliced->per_core[1].synapses, 12 * (24 * n + 2));  // theta
  EXPECT_DOUBLE_EQ(sliced->messages_per_spike, mapping->messages_per_spike);
}

TEST(ChipMappingTest, TooLargeNetworksNameTheLimit) {
  const HardwareProfile profile = OneSliceProfile();
  absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(342, profile);
  EXPECT_EQ(mapping.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(
      Contains(std::string(mapping.status().message()), "fan-in of theta[0] is 4106 > limit 4096"));

  mapping = MapNeuroPnP(100000, profile);
  EXPECT_EQ(mapping.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(Contains(std::string(mapping.status().message()),
                       "needs 1600015 neurons, the chip has 1000000"));

  HardwareProfile small_cores = profile;
  small_cores.chip.neurons_per_core = 32;
  // N = 300: z 10 cores, theta 1, theta' 113, lambda 1, rows 19, residuals 10, counter 1, chi 1.
  mapping = MapNeuroPnP(300, small_cores);
  EXPECT_EQ(mapping.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(
      Contains(std::string(mapping.status().message()), "needs 156 cores, the chip has 120"));

  HardwareProfile small_memory = profile;
  small_memory.chip.synapses_per_core = 100;
  mapping = MapNeuroPnP(15, small_memory);
  EXPECT_EQ(mapping.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(Contains(std::string(mapping.status().message()), "theta[0] needs 182 synapses"));

  EXPECT_EQ(MapNeuroPnP(0, profile).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ChipMappingTest, SynapseMemorySplitsAGroup) {
  HardwareProfile profile = OneSliceProfile();
  profile.chip.synapses_per_core = 1000;
  // theta' neurons have fan-in 3: 333 per core, so 12 x 60 = 720 of them take 3 cores.
  const absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(60, profile);
  ASSERT_TRUE(mapping.ok()) << mapping.status();
  int gated_cores = 0;
  for (const CoreLoad& core : mapping->per_core) {
    EXPECT_LE(core.synapses, 1000);
    EXPECT_LE(core.neurons, profile.chip.neurons_per_core);
    gated_cores += core.layer == "theta'";
  }
  EXPECT_EQ(gated_cores, 3);
}

TEST(ChipMappingTest, LargestFittingIsConsistent) {
  const HardwareProfile profile = OneSliceProfile();
  const int largest = LargestFittingCorrespondences(profile);
  EXPECT_EQ(largest, 341);  // theta's fan-in 12N + 2 <= 4096
  EXPECT_TRUE(MapNeuroPnP(largest, profile).ok());
  EXPECT_FALSE(MapNeuroPnP(largest + 1, profile).ok());

  HardwareProfile small_cores = profile;
  small_cores.chip.neurons_per_core = 32;
  const int small_largest = LargestFittingCorrespondences(small_cores);
  ASSERT_GT(small_largest, 0);
  EXPECT_TRUE(MapNeuroPnP(small_largest, small_cores).ok());
  const absl::StatusOr<ChipMapping> over = MapNeuroPnP(small_largest + 1, small_cores);
  EXPECT_TRUE(Contains(std::string(over.status().message()), "cores, the chip has 120"));
}

TEST(ChipMappingTest, ProblemsPerChipCountsWholeNetworks) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const int per_chip = ProblemsPerChip(15, profile);
  EXPECT_EQ(per_chip, 15);  // 120 cores / 8 per network
  const absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(15, profile);
  ASSERT_TRUE(mapping.ok());
  EXPECT_LE(per_chip * mapping->cores, profile.chip.cores_per_chip);
  EXPECT_GT((per_chip + 1) * mapping->cores, profile.chip.cores_per_chip);
  EXPECT_EQ(ProblemsPerChip(LargestFittingCorrespondences(profile), profile), 15);
  EXPECT_EQ(ProblemsPerChip(342, profile), 0);
}

TEST(EnergyModelTest, ModelCostEqualsTheHandComputedSums) {
  HardwareProfile profile = DefaultLoihi2Profile();
  profile.name = "hand";
  profile.chip.mesh_width_tiles = 8;
  profile.costs = {.synaptic_op_pj = 20,
                   .synaptic_op_ns = 2,
                   .neuron_update_active_pj = 80,
                   .neuron_update_inactive_pj = 50,
                   .neuron_update_active_ns = 8,
                   .neuron_update_inactive_ns = 4,
                   .spike_within_tile_pj = 2,
                   .hop_east_west_pj = 3,
                   .hop_north_south_pj = 4,
                   .barrier_ns = 100,
                   .barrier_max_ns = 400,
                   .barrier_max_tiles = 32,
                   .static_power_w = 0.2};
  ChipMapping mapping;
  mapping.cores = 10;
  mapping.mesh_columns = 2;
  mapping.mesh_rows = 2;
  mapping.busiest_neuron_share = 0.5;
  mapping.busiest_synapse_share = 0.25;
  mapping.messages_per_spike = 2;
  mapping.hops_east_west_per_spike = 1;
  mapping.hops_north_south_per_spike = 0.5;
  // Diameter 2 of 10 (8 x 4 tiles): 100 + 300 * 2 / 10.
  EXPECT_DOUBLE_EQ(BarrierNs(mapping, profile), 160);
  EXPECT_DOUBLE_EQ(SpikeEnergyPj(mapping, profile), 2 * 2 + 1 * 3 + 0.5 * 4);

  const cost::WorkCounts work{.time_steps = 10,
                              .neuron_updates_active = 1000,
                              .neuron_updates_inactive = 500,
                              .synaptic_ops = 2000,
                              .spikes = 100};
  const cost::ChipFigures cost = ModelCost(work, mapping, profile);
  // max((1000 * 8 + 500 * 4) * 0.5, 2000 * 2 * 0.25) + 10 * 160 = 5000 + 1600 ns.
  EXPECT_DOUBLE_EQ(cost.chip_time_s, 6600e-9);
  EXPECT_DOUBLE_EQ(cost.barrier_time_s, 1600e-9);
  // 1000 * 80 + 500 * 50 + 2000 * 20 + 100 * 9 pJ.
  EXPECT_DOUBLE_EQ(cost.dynamic_energy_j, 145900e-12);
  EXPECT_DOUBLE_EQ(cost.static_energy_j, 0.2 * 6600e-9);
  EXPECT_DOUBLE_EQ(cost.dynamic_power_w, 145900e-12 / 6600e-9);
  EXPECT_DOUBLE_EQ(cost.tile_hops, 150);
  EXPECT_EQ(cost.source, "modeled");
  EXPECT_EQ(cost.profile, "hand");
  EXPECT_EQ(cost.time_steps, 10);
  EXPECT_EQ(cost.cores, 10);

  // Phases are priced one by one: a synapse-bound phase and a neuron-bound one.
  const cost::WorkCounts synapse_bound{.time_steps = 1, .synaptic_ops = 10000};
  const std::vector<cost::WorkCounts> phases = {work, synapse_bound};
  const cost::ChipFigures both = ModelCost(phases, mapping, profile);
  EXPECT_DOUBLE_EQ(both.chip_time_s, 6600e-9 + (10000 * 2 * 0.25 + 160) * 1e-9);
  EXPECT_DOUBLE_EQ(both.dynamic_energy_j, (145900 + 10000 * 20) * 1e-12);
  EXPECT_EQ(both.time_steps, 11);

  EXPECT_DOUBLE_EQ(ModelCost(cost::WorkCounts{}, mapping, profile).dynamic_power_w, 0);
}

TEST(EnergyModelTest, PaperMappingBarrierAndSpikeEnergy) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(15, profile);
  ASSERT_TRUE(mapping.ok());
  // Two tiles side by side: diameter 1 of 10.
  EXPECT_DOUBLE_EQ(BarrierNs(*mapping, profile), 113 + (465 - 113) * 0.1);
  EXPECT_DOUBLE_EQ(SpikeEnergyPj(*mapping, profile), (284 * 1.7 + 16 * 3.0) / 254);
}

TEST(EnergyModelTest, PaperSettingsLandInAPlausibleRegime) {
  const HardwareProfile& profile = DefaultLoihi2Profile();
  const PaperSettings& paper = profile.neuropnp;
  const absl::StatusOr<ChipMapping> mapping = MapNeuroPnP(paper.correspondences, profile);
  ASSERT_TRUE(mapping.ok());
  const neuropnp::Topology neurons(paper.correspondences, neuropnp::SynapseLayout::kPaperDense,
                                   neuropnp::Verification::kAlgebraic);
  // The expected sample: 6 gates open; 3 to 6 outliers of 15 leave ~11 inliers.
  const int gated = 6, inliers = 11;
  const int64_t L = paper.hypotheses, K = paper.inverse_iterations, G = paper.gradient_steps;
  const std::vector<cost::WorkCounts> phases = {
      neuropnp::SamplingWork(neurons, gated).Repeated(L),
      neuropnp::GradientStepWork(neurons, gated).Repeated(L * K * G),
      neuropnp::InstallBiasWork(neurons).Repeated(L * K),
      neuropnp::VerificationWork(neurons, inliers).Repeated(L)};
  const cost::ChipFigures cost = ModelCost(phases, *mapping, profile);
  EXPECT_EQ(cost.time_steps, L * (1 + K * (2 * G + 1) + 2));
  EXPECT_EQ(cost.source, "modeled");
  EXPECT_EQ(cost.profile, "loihi2-davies2018");

  cost::WorkCounts total;
  for (const cost::WorkCounts& phase : phases) total += phase;
  const cost::ChipFigures aggregated = ModelCost(total, *mapping, profile);
  // The max of sums never exceeds the sum of per-phase maxes.
  EXPECT_LE(aggregated.chip_time_s, cost.chip_time_s * (1 + 1e-12));
  EXPECT_DOUBLE_EQ(aggregated.dynamic_energy_j, cost.dynamic_energy_j);

  std::printf(
      "[paper settings N=15 L=100 K=10 G=50 |z|=6] steps %lld, cores %d, time %.2f ms "
      "(barriers %.2f ms; aggregated %.2f ms), dynamic energy %.3f mJ, static energy %.2f mJ, "
      "dynamic power %.2f mW\n",
      static_cast<long long>(cost.time_steps), cost.cores, cost.chip_time_s * 1e3,
      cost.barrier_time_s * 1e3, aggregated.chip_time_s * 1e3, cost.dynamic_energy_j * 1e3,
      cost.static_energy_j * 1e3, cost.dynamic_power_w * 1e3);
  // The paper measured ~20 ms and a few mW on a chip; the model must land within orders of it.
  EXPECT_GT(cost.chip_time_s, 1e-3);
  EXPECT_LT(cost.chip_time_s, 1.0);
  EXPECT_GT(cost.dynamic_power_w, 1e-4);
  EXPECT_LT(cost.dynamic_power_w, 0.1);
}

TEST(CpuEnergyMeterTest, ReportsANonNegativeLabeledFigure) {
  CpuEnergyMeter meter(HostCpuPowerOf());
  volatile double sink = 0;
  for (int i = 0; i < 2000000; ++i) sink = sink + i * 1e-9;
  const cost::Energy energy = meter.Read();
  EXPECT_GE(energy.joules, 0);
  EXPECT_GE(meter.CpuSeconds(), 0);
  EXPECT_TRUE(energy.source == "measured" || energy.source == "modeled") << energy.source;
  EXPECT_EQ(meter.measuring(), energy.source == "measured");
  std::printf("[cpu meter] %.6f J over %.4f s CPU: %s\n", energy.joules, meter.CpuSeconds(),
              cost::SourceAndDetail(energy).c_str());
}

void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

TEST(CpuEnergyMeterTest, SumsRaplPackageZonesAcrossAWrap) {
  const std::filesystem::path root =
      std::filesystem::path(testing::TempDir()) / "neuropose_fake_powercap";
  std::filesystem::remove_all(root);
  WriteFile(root / "intel-rapl:0" / "energy_uj", "1000\n");
  WriteFile(root / "intel-rapl:0" / "max_energy_range_uj", "10000\n");
  WriteFile(root / "intel-rapl:0:0" / "energy_uj", "999999\n");  // a sub-zone: skipped
  WriteFile(root / "intel-rapl:1" / "energy_uj", "50\n");
  WriteFile(root / "intel-rapl:1" / "max_energy_range_uj", "1000\n");
  CpuEnergyMeter meter(HostCpuPowerOf(), root.string());
  ASSERT_TRUE(meter.measuring());
  WriteFile(root / "intel-rapl:0" / "energy_uj", "500\n");  // wrapped: 10000 - 1000 + 500
  WriteFile(root / "intel-rapl:1" / "energy_uj", "150\n");
  const cost::Energy energy = meter.Read();
  EXPECT_DOUBLE_EQ(energy.joules, (9500 + 100) * 1e-6);
  EXPECT_TRUE(Contains(cost::SourceAndDetail(energy), "measured: RAPL"));

  // An unreadable counter (root-only on recent kernels) falls back to the model.
  std::filesystem::remove(root / "intel-rapl:1" / "energy_uj");
  CpuEnergyMeter fallback(HostCpuPowerOf(), root.string());
  EXPECT_FALSE(fallback.measuring());
  EXPECT_TRUE(Contains(cost::SourceAndDetail(fallback.Read()), "modeled: process CPU time"));
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace neuropose::backends::loihi2
