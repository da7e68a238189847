#include "backends/host_meters.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"

namespace neuropose::backends {
namespace {

// Reads a powercap counter (one decimal integer, in uJ).
bool ReadMicrojoules(const std::string& path, double* out) {
  std::ifstream file(path);
  long long value = 0;
  if (!(file >> value) || value < 0) return false;
  *out = static_cast<double>(value);
  return true;
}

}  // namespace

double ProcessCpuSeconds() {
  timespec now{};
  if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now) != 0) return 0;
  return static_cast<double>(now.tv_sec) + static_cast<double>(now.tv_nsec) * 1e-9;
}

CpuEnergyMeter::CpuEnergyMeter(HostCpuPower power, std::string powercap_root)
    : power_(std::move(power)), powercap_root_(std::move(powercap_root)) {
  Restart();
}

void CpuEnergyMeter::Restart() {
  zones_.clear();
  std::error_code error;
  std::filesystem::directory_iterator it(powercap_root_, error);
  std::vector<Zone> zones;
  bool all_readable = true;
  for (; !error && it != std::filesystem::directory_iterator(); it.increment(error)) {
    const std::string name = it->path().filename().string();
    // Package zones only: "intel-rapl:0", not its sub-zones "intel-rapl:0:0".
    if (name.rfind("intel-rapl:", 0) != 0 || std::count(name.begin(), name.end(), ':') != 1) {
      continue;
    }
    Zone zone;
    zone.energy_path = (it->path() / "energy_uj").string();
    if (!ReadMicrojoules(zone.energy_path, &zone.start_uj) ||
        !ReadMicrojoules((it->path() / "max_energy_range_uj").string(), &zone.max_range_uj)) {
      all_readable = false;  // e.g. root-only energy_uj: a partial sum would mislead
      break;
    }
    zones.push_back(std::move(zone));
  }
  if (all_readable) zones_ = std::move(zones);
  start_cpu_s_ = ProcessCpuSeconds();
}

double CpuEnergyMeter::CpuSeconds() const {
  return std::max(0.0, ProcessCpuSeconds() - start_cpu_s_);
}

cost::Energy CpuEnergyMeter::Read() const {
  cost::Energy energy;
  if (!zones_.empty()) {
    double microjoules = 0;
    bool ok = true;
    for (const Zone& zone : zones_) {
      double now = 0;
      if (!ReadMicrojoules(zone.energy_path, &now)) {
        ok = false;
        break;
      }
      // The counter wraps at max_energy_range_uj; one wrap per interval at most is assumed.
      microjoules +=
          now >= zone.start_uj ? now - zone.start_uj : now + zone.max_range_uj - zone.start_uj;
    }
    if (ok) {
      energy.joules = microjoules * 1e-6;
      energy.source = "measured";
      energy.detail = absl::StrCat("RAPL package energy (", zones_.size(),
                                   " powercap intel-rapl zone(s), every process on the package)");
      return energy;
    }
  }
  energy.joules = CpuSeconds() * power_.watts_per_core;
  energy.source = "modeled";
  energy.detail = absl::StrCat("process CPU time x ", power_.watts_per_core, " W per core (",
                               power_.source, "; RAPL not readable)");
  return energy;
}

}  // namespace neuropose::backends
