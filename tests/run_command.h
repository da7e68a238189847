// Runs a shell command for a test and collects what it printed on stdout.
#pragma once

#include <cstdio>
#include <string>

#include <sys/wait.h>

namespace neuropose::test_support {

struct CommandRun {
  int exit_code = -1;  // -1 when it could not run or did not exit normally
  std::string out;
};

inline CommandRun RunCommand(const std::string& command) {
  CommandRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  size_t n = 0;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) run.out.append(buffer, n);
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

}  // namespace neuropose::test_support
