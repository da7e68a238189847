// The neuropose CLI's subcommands. Each returns the process exit code:
// 0 success, 1 usage or I/O error, 3 when some problems of a batch failed.
#pragma once

#include <string>
#include <vector>

namespace neuropose::client {

inline constexpr int kExitOk = 0;
inline constexpr int kExitUsage = 1;
inline constexpr int kExitSomeFailed = 3;

int RunSolve(const std::vector<std::string>& args);
int RunDemo(const std::vector<std::string>& args);
int RunEval(const std::vector<std::string>& args);

}  // namespace neuropose::client
