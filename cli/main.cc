// neuropose: solve robust PnP problems with NeuroPnP and classical baselines.
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "cli/commands.h"
#include "neuropose/version.h"

namespace {

constexpr char kUsage[] =
    "neuropose <command> [flags]\n"
    "  solve      solve JSON Lines PnP problems from stdin or --input (see docs/cli.md)\n"
    "  demo       solve a built-in scenario with every backend, side by side\n"
    "  eval pnp   the paper's validation experiment (AUC, rotation, translation vs outliers)\n"
    "  eval loihi the paper's Loihi 2 experiment (its Fig. 6: AUC, power, runtime; one thread)\n"
    "  pose --events FILE [--model builtin]   events to poses: SPose landmarks, then PnP\n"
    "  events info FILE   an event recording's format, resolution, counts, times and skips\n"
    "  events convert FILE --to csv|evt2|evt3|aedat4 --out FILE   re-encode an event recording\n"
    "  events stack FILE --window-ms MS --frames J --out FILE.png   draw an event stack\n"
    "  simulate --out FILE [--truth F.jsonl] [--mesh/--landmarks/--trajectory/--camera F]\n"
    "             events and ground truth from a rendered scene (built-in without files)\n"
    "  solve --server ADDR   the same, solved by a running neuroposed\n"
    "  stream --server ADDR  stream JSON Lines frames (--input, stdin or --demo_frames N)\n"
    "  stream --server ADDR --events FILE [--model builtin] [--realtime]   events to poses\n"
    "  health --server ADDR  the daemon's grpc.health.v1 status\n"
    "  backends --server ADDR  the daemon's backend pools\n"
    "Flags: --helpfull lists them all.";

int Dispatch(const std::string& command, const std::vector<std::string>& args) {
  if (command == "solve") return neuropose::cli::RunSolve(args);
  if (command == "demo") return neuropose::cli::RunDemo(args);
  if (command == "eval") return neuropose::cli::RunEval(args);
  if (command == "events") return neuropose::cli::RunEvents(args);
  if (command == "simulate") return neuropose::cli::RunSimulate(args);
  if (command == "pose") return neuropose::cli::RunPose(args);
  if (command == "stream") return neuropose::cli::RunStream(args);
  if (command == "health") return neuropose::cli::RunHealth(args);
  if (command == "backends") return neuropose::cli::RunBackends(args);
  std::fprintf(stderr, "neuropose: unknown command '%s'\n%s\n", command.c_str(), kUsage);
  return neuropose::cli::kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  absl::FlagsUsageConfig usage_config;
  usage_config.version_string = [] { return std::string("neuropose " NEUROPOSE_VERSION "\n"); };
  absl::SetFlagsUsageConfig(usage_config);
  absl::SetProgramUsageMessage(kUsage);
  // Flags may be spelled with dashes (--tls-ca) or underscores (--tls_ca).
  std::vector<std::string> raw(argv, argv + argc);
  for (size_t i = 1; i < raw.size(); ++i) {
    if (raw[i] == "--") break;
    if (raw[i].rfind("--", 0) != 0) continue;
    const size_t end = std::min(raw[i].find('='), raw[i].size());
    for (size_t c = 2; c < end; ++c) {
      if (raw[i][c] == '-') raw[i][c] = '_';
    }
  }
  std::vector<char*> raw_pointers;
  for (std::string& arg : raw) raw_pointers.push_back(arg.data());
  const std::vector<char*> positional =
      absl::ParseCommandLine(static_cast<int>(raw_pointers.size()), raw_pointers.data());
  std::vector<std::string> args(positional.begin() + 1, positional.end());
  if (args.empty()) {
    std::fprintf(stderr, "%s\n", kUsage);
    return neuropose::cli::kExitUsage;
  }
  const std::string command = args.front();
  args.erase(args.begin());
  int code = 0;
  // A last line of defence: every command turns bad input into a message itself; an exception
  // that still escapes is a bug, reported in one line rather than as an abort.
  try {
    code = Dispatch(command, args);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "neuropose: internal error (uncaught exception): %s\n", e.what());
    return neuropose::cli::kExitUsage;
  } catch (...) {
    std::fprintf(stderr, "neuropose: internal error (uncaught exception)\n");
    return neuropose::cli::kExitUsage;
  }
  // Output that never arrived is a failure, whatever the command thought (a full disk, a
  // closed pipe).
  errno = 0;
  if (std::fflush(stdout) != 0 || std::ferror(stdout)) {
    std::fprintf(stderr, "neuropose: writing standard output failed%s%s\n", errno != 0 ? ": " : "",
                 errno != 0 ? std::strerror(errno) : "");
    return neuropose::cli::kExitUsage;
  }
  return code;
}
