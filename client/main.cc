// neuropose: solve robust PnP problems with NeuroPnP and classical baselines.
#include <cstdio>
#include <string>
#include <vector>

#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "client/commands.h"

namespace {

constexpr char kUsage[] =
    "neuropose <command> [flags]\n"
    "  solve      solve JSON Lines PnP problems from stdin or --input (see README)\n"
    "  demo       solve a built-in scenario with every backend, side by side\n"
    "  eval pnp   the paper's validation experiment (AUC, rotation, translation vs outliers)\n"
    "  eval loihi the paper's Loihi 2 experiment (its Fig. 6: AUC, power, runtime; one thread)\n"
    "Flags: --helpfull lists them all.";

}  // namespace

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage(kUsage);
  const std::vector<char*> positional = absl::ParseCommandLine(argc, argv);
  std::vector<std::string> args(positional.begin() + 1, positional.end());
  if (args.empty()) {
    std::fprintf(stderr, "%s\n", kUsage);
    return neuropose::client::kExitUsage;
  }
  const std::string command = args.front();
  args.erase(args.begin());
  if (command == "solve") return neuropose::client::RunSolve(args);
  if (command == "demo") return neuropose::client::RunDemo(args);
  if (command == "eval") return neuropose::client::RunEval(args);
  std::fprintf(stderr, "neuropose: unknown command '%s'\n%s\n", command.c_str(), kUsage);
  return neuropose::client::kExitUsage;
}
