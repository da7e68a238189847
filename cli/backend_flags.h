// Command-line flags that configure the backends, shared by every subcommand.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "backends/registry.h"

namespace neuropose::cli {

// The BackendConfig the flags describe, running `default_network` ("paper" or "v2") unless
// --network names one; INVALID_ARGUMENT for a bad flag value.
absl::StatusOr<backends::BackendConfig> BackendConfigFromFlags(
    const std::string& default_network = "paper");

// A backend by method label: a registry name, "cpu-fast" (cpu with every beyond-paper option
// of the paper's network, neuropnp::FastOptions()) or "cpu-v2" (cpu running the v2 network,
// neuropnp::V2Options()) or "loihi2-v2" (loihi2 running v2, loihi2::Loihi2V2Options()).
// INVALID_ARGUMENT for an unknown label.
absl::StatusOr<std::unique_ptr<backends::PoseBackend>> MakeMethod(
    const std::string& label, const backends::BackendConfig& config);

}  // namespace neuropose::cli
