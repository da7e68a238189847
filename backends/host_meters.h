// Time and energy on the host: a wall-clock stopwatch, CPU time, and a meter of the CPU's
// energy (measured by RAPL where readable, else modeled from CPU time).
#pragma once

#include <chrono>
#include <string>
#include <vector>

#include <time.h>

#include "cost/figures.h"

namespace neuropose::backends {

class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// The calling thread's CPU time (user + system), in seconds.
inline double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Host power per busy core, for the modeled energy of work that runs on the CPU.
struct HostCpuPower {
  double watts_per_core = 0;
  std::string source;  // where the figure comes from, quoted in every figure priced with it
};

// The process's CPU time (user + system, every thread), in seconds.
double ProcessCpuSeconds();

// Meters the host CPU's energy from construction (or Restart) to Read.
//   - Measured when Linux powercap RAPL counters are readable: the sum over the package zones
//     <powercap_root>/intel-rapl:<n>/energy_uj (read-only; sub-zones intel-rapl:<n>:<m> are parts
//     of their package and skipped), each unwrapped with its max_energy_range_uj. RAPL counts the
//     whole package, every process included.
//   - Otherwise modeled: this process's CPU time x the given power per core.
// Kernels since 5.10 make energy_uj readable by root only, so non-root runs are modeled.
// Not thread-safe; Read is const and may be called repeatedly.
class CpuEnergyMeter {
 public:
  // `power` prices CPU time when RAPL is not readable (its source is quoted in the figure's).
  explicit CpuEnergyMeter(HostCpuPower power, std::string powercap_root = "/sys/class/powercap");

  void Restart();
  // The energy since the (re)start: source "measured" with RAPL, else "modeled"; the detail says
  // how.
  cost::Energy Read() const;
  // This process's CPU time since the (re)start (user + system, every thread).
  double CpuSeconds() const;
  // True when the RAPL counters were readable at the last (re)start.
  bool measuring() const { return !zones_.empty(); }

 private:
  struct Zone {
    std::string energy_path;
    double max_range_uj = 0;
    double start_uj = 0;
  };

  HostCpuPower power_;
  std::string powercap_root_;
  std::vector<Zone> zones_;
  double start_cpu_s_ = 0;
};

}  // namespace neuropose::backends
