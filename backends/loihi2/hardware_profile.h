// Every width, limit and constant of an emulated neuromorphic chip, in one place. The values
// live in a data file (backends/loihi2/profiles/*.json, compiled in), each with its source;
// nothing else in the backend hard-codes them.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "backends/host_meters.h"

namespace neuropose::backends::loihi2 {

// The integer datapath the bit-accurate executor runs under.
struct DatapathProfile {
  // Synaptic weight mantissa bits (Lava Dense: mixed-sign 8-bit, values in [-256, 254], even).
  int weight_bits = 8;
  // Neuron state bits; state saturates at +-(2^(state_bits - 1) - 1).
  int state_bits = 24;
  // Graded spike payload bits.
  int spike_payload_bits = 24;
  // Dendritic accumulator bits; the accumulated synaptic input wraps at this width.
  int accumulator_bits = 24;
  // Fixed-point exponents of the step sizes in the paper's rule alpha_bar = ceil(alpha *
  // 2^alpha_exp) (beta likewise), used when step_mantissa_bits is 0.
  int alpha_exp = 10;
  int beta_exp = 8;
  // Significant bits of the step-size multipliers alpha and beta / M^2 of the neuron program:
  // each is rounded to nearest with an exponent chosen per problem so that its mantissa has
  // this many bits. 0 keeps the paper's rule above (at alpha = 0.005 it gives alpha_bar = 6, a
  // step 17% larger than alpha).
  int step_mantissa_bits = 8;
  // Parallel synapse groups carrying each real weight: group k holds the 8-bit mantissas of what
  // groups 0..k-1 left over, with its own exponent, and the dendrite sums them (about
  // weight_slices * (weight_bits - 1) significant bits). 1 is the paper's single group.
  int weight_slices = 2;
  // Headroom of the theta and lambda states over the norm M, in bits: the executor gives the
  // states F = state_bits - 1 - ceil(log2(M)) - state_headroom_bits fraction bits (value =
  // integer / 2^F), so that |theta| <= 2^headroom M fits (block floating point per problem).
  int state_headroom_bits = 2;
  // Entries of the host-built inverse-square-root table (a power of two).
  int rsqrt_table_entries = 256;
  // Newton steps after the table look-up.
  int rsqrt_newton_steps = 2;
};

// Capacity limits a mapping must respect, and the layout it is placed on.
struct ChipLimits {
  int cores_per_chip = 0;           // usable neuro-cores
  int neurons_per_core = 0;         // logical neurons
  int synapses_per_core = 0;        // synaptic memory, in weights of weight_bits
  int fan_in_per_neuron = 0;        // synapses into one neuron
  int physical_cores_per_chip = 0;  // for reports; mappings use cores_per_chip
  int neurons_per_chip = 0;         // chip-level caps, checked besides the per-core ones
  int64_t synapses_per_chip = 0;
  // Cores are numbered row-major onto a 2D mesh of tiles: core c sits in tile c / cores_per_tile,
  // at column tile % mesh_width_tiles (east-west) and row tile / mesh_width_tiles (north-south).
  int cores_per_tile = 0;
  int mesh_width_tiles = 0;
};

// Costs per event, for the latency and energy model.
struct EventCosts {
  double synaptic_op_pj = 0, synaptic_op_ns = 0;
  double neuron_update_active_pj = 0, neuron_update_inactive_pj = 0;
  double neuron_update_active_ns = 0, neuron_update_inactive_ns = 0;
  double spike_within_tile_pj = 0;
  double hop_east_west_pj = 0, hop_north_south_pj = 0;
  double barrier_ns = 0;  // one barrier synchronization of a time step, on one tile
  // The barrier over barrier_max_tiles tiles; in between the model interpolates linearly in the
  // mesh diameter of the tiles a mapping uses.
  double barrier_max_ns = 0;
  int barrier_max_tiles = 0;
  double static_power_w = 0;  // the chip's static power while a job holds it
};

// The host CPU, for the CPU energy meter when RAPL counters are not readable.
struct HostCpuProfile {
  double power_per_core_w = 0;  // watts per busy core (CPU time x this = modeled joules)
};

// The paper's NeuroPnP settings for its Loihi 2 run (see loihi2_options.h).
struct PaperSettings {
  int correspondences = 0;     // N of the paper's Loihi experiment
  double norm = 0;             // M
  int inverse_iterations = 0;  // K
  int gradient_steps = 0;      // G
  int hypotheses = 0;          // L
  double alpha = 0, beta = 0;
  double expected_sample_size = 0;
};

struct HardwareProfile {
  std::string name;  // e.g. "loihi2-davies2018"
  DatapathProfile datapath;
  ChipLimits chip;
  EventCosts costs;
  HostCpuProfile host_cpu;
  PaperSettings neuropnp;
  // Where each figure comes from, as the data file states it (for reports): one line per
  // constant, "section.field = value unit: source".
  std::string sources;
};

// The built-in profile (the paper's Loihi 2 settings and the DESIGN.md Sec. 3 constants).
const HardwareProfile& DefaultLoihi2Profile();

// The profile's host power per core, for modeled CPU energy, naming the profile as its source.
backends::HostCpuPower HostCpuPowerOf(const HardwareProfile& profile = DefaultLoihi2Profile());

// Parses a profile data file's text. INVALID_ARGUMENT naming the bad field. Every number in the
// file must be a constant {"value": v, "unit": "...", "source": "..."} with a non-empty unit and
// source; the fields above are required, range-checked, and integers where the struct has int.
// Never throws.
absl::StatusOr<HardwareProfile> ParseHardwareProfile(const std::string& json_text);

// The text of backends/loihi2/profiles/loihi2.json, compiled in (no runtime path).
const std::string& EmbeddedLoihi2ProfileJson();

}  // namespace neuropose::backends::loihi2
