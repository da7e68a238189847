// The neuropose CLI's subcommands. Each returns the process exit code:
// 0 success, 1 usage or I/O error, 3 when some problems of a batch failed, 4 when the daemon
// cannot be reached or is not serving.
#pragma once

#include <string>
#include <vector>

namespace neuropose::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitUsage = 1;
inline constexpr int kExitSomeFailed = 3;
inline constexpr int kExitUnavailable = 4;

int RunSolve(const std::vector<std::string>& args);
int RunDemo(const std::vector<std::string>& args);
int RunEval(const std::vector<std::string>& args);
// Event-camera recordings: events info FILE, events convert FILE --to F --out FILE.
int RunEvents(const std::vector<std::string>& args);
// Events and ground truth from a rendered scene: simulate [--mesh ...] --out FILE.
int RunSimulate(const std::vector<std::string>& args);
// Events to poses with an SPose model: pose --events FILE [--model NAME].
int RunPose(const std::vector<std::string>& args);
// Against a running neuroposed (--server).
int RunRemoteSolve();
int RunStream(const std::vector<std::string>& args);
int RunHealth(const std::vector<std::string>& args);
int RunBackends(const std::vector<std::string>& args);

}  // namespace neuropose::cli
