#include "backends/loihi2/hardware_profile.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"

namespace neuropose::backends::loihi2 {
namespace {

using Json = nlohmann::json;

absl::Status FieldError(const std::string& path, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("profile field ", path, ": ", what));
}

bool NonEmptyString(const Json& object, const char* key) {
  const auto it = object.find(key);
  return it != object.end() && it->is_string() && !it->get<std::string>().empty();
}

// Every number of the file must sit in a constant {value, unit, source}: a bare number would be
// a figure without a source.
absl::Status CheckConstants(const Json& node, const std::string& path) {
  if (node.is_number()) {
    return FieldError(path, "is a bare number; write it as {\"value\", \"unit\", \"source\"}");
  }
  if (node.is_array()) {
    for (size_t i = 0; i < node.size(); ++i) {
      absl::Status status = CheckConstants(node[i], absl::StrCat(path, "[", i, "]"));
      if (!status.ok()) return status;
    }
    return absl::OkStatus();
  }
  if (!node.is_object()) return absl::OkStatus();
  if (node.contains("value")) {
    if (!node["value"].is_number()) return FieldError(path, "value is not a number");
    if (!NonEmptyString(node, "unit")) return FieldError(path, "has no unit");
    if (!NonEmptyString(node, "source")) return FieldError(path, "has no source");
    for (const auto& [key, child] : node.items()) {
      if (key == "value") continue;
      absl::Status status = CheckConstants(child, absl::StrCat(path, ".", key));
      if (!status.ok()) return status;
    }
    return absl::OkStatus();
  }
  for (const auto& [key, child] : node.items()) {
    absl::Status status = CheckConstants(child, path.empty() ? key : absl::StrCat(path, ".", key));
    if (!status.ok()) return status;
  }
  return absl::OkStatus();
}

// Reads the required constants of one file, keeping the first error and the source lines.
class Reader {
 public:
  explicit Reader(const Json& root) : root_(root) {}

  void Int(const char* section, const char* key, int* out, int64_t min,
           int64_t max = std::numeric_limits<int>::max()) {
    int64_t value = 0;
    Int64(section, key, &value, min, max);
    if (status_.ok()) *out = static_cast<int>(value);
  }

  void Int64(const char* section, const char* key, int64_t* out, int64_t min,
             int64_t max = std::numeric_limits<int64_t>::max()) {
    const Json* value = Find(section, key);
    if (value == nullptr) return;
    const std::string path = absl::StrCat(section, ".", key);
    const bool too_big =
        value->is_number_unsigned() &&
        value->get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
    if (!value->is_number_integer() || too_big) {
      return Fail(FieldError(path, "must be an integer"));
    }
    const int64_t v = value->get<int64_t>();
    if (v < min || v > max) {
      return Fail(FieldError(path, absl::StrCat(v, " is outside [", min, ", ", max, "]")));
    }
    *out = v;
  }

  // Accepts values in [min, +inf) (or (min, +inf) when `exclusive`), finite.
  void Double(const char* section, const char* key, double* out, double min, bool exclusive) {
    const Json* value = Find(section, key);
    if (value == nullptr) return;
    const std::string path = absl::StrCat(section, ".", key);
    const double v = value->get<double>();
    if (!std::isfinite(v) || v < min || (exclusive && v == min)) {
      return Fail(FieldError(path, absl::StrCat(v, " must be ", exclusive ? "> " : ">= ", min)));
    }
    *out = v;
  }

  void Fail(absl::Status status) {
    if (status_.ok()) status_ = std::move(status);
  }
  const absl::Status& status() const { return status_; }
  const std::string& sources() const { return sources_; }

 private:
  // The constant's value, after CheckConstants vouched for its form; records its source line.
  const Json* Find(const char* section, const char* key) {
    if (!status_.ok()) return nullptr;
    const std::string path = absl::StrCat(section, ".", key);
    const auto s = root_.find(section);
    if (s == root_.end() || !s->is_object()) {
      Fail(FieldError(section, "missing section"));
      return nullptr;
    }
    const auto c = s->find(key);
    if (c == s->end()) {
      Fail(FieldError(path, "missing"));
      return nullptr;
    }
    if (!c->is_object() || !c->contains("value")) {
      Fail(FieldError(path, "is not a constant {\"value\", \"unit\", \"source\"}"));
      return nullptr;
    }
    const Json& value = (*c)["value"];
    absl::StrAppend(&sources_, path, " = ",
                    value.is_number_float() ? absl::StrCat(value.get<double>())
                                            : absl::StrCat(value.get<int64_t>()),
                    " ", (*c)["unit"].get<std::string>(), ": ", (*c)["source"].get<std::string>(),
                    "\n");
    return &value;
  }

  const Json& root_;
  absl::Status status_;
  std::string sources_;
};

}  // namespace

absl::StatusOr<HardwareProfile> ParseHardwareProfile(const std::string& json_text) {
  const Json root = Json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return absl::InvalidArgumentError("profile is not valid JSON");
  if (!root.is_object()) return absl::InvalidArgumentError("profile is not a JSON object");
  RETURN_IF_ERROR(CheckConstants(root, ""));

  HardwareProfile profile;
  if (!NonEmptyString(root, "name")) return FieldError("name", "missing or not a string");
  profile.name = root["name"].get<std::string>();

  Reader r(root);
  DatapathProfile& d = profile.datapath;
  // Widths beyond 62 bits would overflow the int64 arithmetic of the executor.
  r.Int("datapath", "weight_bits", &d.weight_bits, 1, 16);
  r.Int("datapath", "state_bits", &d.state_bits, 2, 62);
  r.Int("datapath", "spike_payload_bits", &d.spike_payload_bits, 1, 62);
  r.Int("datapath", "accumulator_bits", &d.accumulator_bits, 2, 62);
  r.Int("datapath", "alpha_exp", &d.alpha_exp, 0, 62);
  r.Int("datapath", "beta_exp", &d.beta_exp, 0, 62);
  r.Int("datapath", "step_mantissa_bits", &d.step_mantissa_bits, 0, 16);
  r.Int("datapath", "weight_slices", &d.weight_slices, 1, 4);
  r.Int("datapath", "state_headroom_bits", &d.state_headroom_bits, 0, 62);
  r.Int("datapath", "rsqrt_table_entries", &d.rsqrt_table_entries, 1, 1 << 20);
  r.Int("datapath", "rsqrt_newton_steps", &d.rsqrt_newton_steps, 0, 16);
  if (r.status().ok() && (d.rsqrt_table_entries & (d.rsqrt_table_entries - 1)) != 0) {
    r.Fail(FieldError("datapath.rsqrt_table_entries", "must be a power of two"));
  }

  ChipLimits& c = profile.chip;
  r.Int("chip", "cores_per_chip", &c.cores_per_chip, 1);
  r.Int("chip", "physical_cores_per_chip", &c.physical_cores_per_chip, 1);
  r.Int("chip", "neurons_per_core", &c.neurons_per_core, 1);
  r.Int("chip", "neurons_per_chip", &c.neurons_per_chip, 1);
  r.Int("chip", "synapses_per_core", &c.synapses_per_core, 1);
  r.Int64("chip", "synapses_per_chip", &c.synapses_per_chip, 1);
  r.Int("chip", "fan_in_per_neuron", &c.fan_in_per_neuron, 1);
  r.Int("chip", "cores_per_tile", &c.cores_per_tile, 1);
  r.Int("chip", "mesh_width_tiles", &c.mesh_width_tiles, 1);
  if (r.status().ok() && c.cores_per_chip > c.physical_cores_per_chip) {
    r.Fail(FieldError("chip.cores_per_chip", "exceeds chip.physical_cores_per_chip"));
  }

  EventCosts& e = profile.costs;
  r.Double("costs", "synaptic_op_pj", &e.synaptic_op_pj, 0, false);
  r.Double("costs", "synaptic_op_ns", &e.synaptic_op_ns, 0, false);
  r.Double("costs", "neuron_update_active_pj", &e.neuron_update_active_pj, 0, false);
  r.Double("costs", "neuron_update_inactive_pj", &e.neuron_update_inactive_pj, 0, false);
  r.Double("costs", "neuron_update_active_ns", &e.neuron_update_active_ns, 0, false);
  r.Double("costs", "neuron_update_inactive_ns", &e.neuron_update_inactive_ns, 0, false);
  r.Double("costs", "spike_within_tile_pj", &e.spike_within_tile_pj, 0, false);
  r.Double("costs", "hop_east_west_pj", &e.hop_east_west_pj, 0, false);
  r.Double("costs", "hop_north_south_pj", &e.hop_north_south_pj, 0, false);
  r.Double("costs", "barrier_ns", &e.barrier_ns, 0, false);
  r.Double("costs", "barrier_max_ns", &e.barrier_max_ns, 0, false);
  r.Int("costs", "barrier_max_tiles", &e.barrier_max_tiles, 1);
  r.Double("costs", "static_power_w", &e.static_power_w, 0, false);
  if (r.status().ok() && e.barrier_max_ns < e.barrier_ns) {
    r.Fail(FieldError("costs.barrier_max_ns", "is below costs.barrier_ns"));
  }

  r.Double("host_cpu", "power_per_core_w", &profile.host_cpu.power_per_core_w, 0, true);

  PaperSettings& p = profile.neuropnp;
  r.Int("neuropnp", "correspondences", &p.correspondences, 1);
  r.Double("neuropnp", "norm", &p.norm, 0, true);
  r.Int("neuropnp", "inverse_iterations", &p.inverse_iterations, 1);
  r.Int("neuropnp", "gradient_steps", &p.gradient_steps, 1);
  r.Int("neuropnp", "hypotheses", &p.hypotheses, 1);
  r.Double("neuropnp", "alpha", &p.alpha, 0, true);
  r.Double("neuropnp", "beta", &p.beta, 0, true);
  r.Double("neuropnp", "expected_sample_size", &p.expected_sample_size, 0, true);

  if (!r.status().ok()) return r.status();
  profile.sources = r.sources();
  return profile;
}

const HardwareProfile& DefaultLoihi2Profile() {
  static const HardwareProfile* const profile = [] {
    absl::StatusOr<HardwareProfile> parsed = ParseHardwareProfile(EmbeddedLoihi2ProfileJson());
    if (!parsed.ok()) {
      // The embedded file is checked by tests/loihi2_model_test.cc; reaching this is a build bug.
      std::fprintf(stderr, "built-in Loihi 2 profile: %s\n",
                   std::string(parsed.status().message()).c_str());
      std::abort();
    }
    return new HardwareProfile(*std::move(parsed));
  }();
  return *profile;
}

backends::HostCpuPower HostCpuPowerOf(const HardwareProfile& profile) {
  return {.watts_per_core = profile.host_cpu.power_per_core_w,
          .source = absl::StrCat("profile ", profile.name, " host_cpu.power_per_core_w")};
}

}  // namespace neuropose::backends::loihi2
