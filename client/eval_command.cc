// neuropose eval pnp: placeholder until eval/ lands.
#include <cstdio>

#include "client/commands.h"

namespace neuropose::client {
int RunEval(const std::vector<std::string>&) {
  std::fprintf(stderr, "neuropose eval: not built yet\n");
  return kExitUsage;
}
}  // namespace neuropose::client
