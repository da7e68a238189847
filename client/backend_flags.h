// Command-line flags that configure the backends, shared by every subcommand.
#pragma once

#include "absl/status/statusor.h"
#include "backends/registry.h"

namespace neuropose::client {

// The BackendConfig the flags describe; INVALID_ARGUMENT for a bad flag value.
absl::StatusOr<backends::BackendConfig> BackendConfigFromFlags();

}  // namespace neuropose::client
