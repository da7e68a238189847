// What a piece of work cost, in the two forms every part reports: energy (measured or
// modeled) and the figures of a modeled neuromorphic chip. NeuroPnP's and SPose's chip runs,
// the daemon's jobs and the CLI's reports all use these; server/proto_convert.h turns them into
// the wire API's messages.
#pragma once

#include <cstdint>
#include <string>

namespace neuropose::cost {

// Energy drawn by some work.
struct Energy {
  double joules = 0;
  // "measured" (e.g. RAPL counters) or "modeled" (e.g. CPU time x power per core, or a chip
  // model); `detail` says how, naming the constants' sources.
  std::string source;
  std::string detail;
};

// "source: detail", for reports that carry one string.
inline std::string SourceAndDetail(const Energy& energy) {
  return energy.detail.empty() ? energy.source : energy.source + ": " + energy.detail;
}

// Figures of work priced on a modeled chip. Every time and energy here is modeled from the work
// counts and the named hardware profile's constants (`source` is always "modeled").
struct ChipFigures {
  std::string profile;  // the hardware profile's name
  std::string source = "modeled";
  int cores = 0;  // neuro-cores the mapping uses
  int chips = 0;  // chips the mapping spans (0: not reported; a NeuroPnP network fits one)
  // Networks of this size that fit one chip together (the daemon's queue can pack them).
  int problems_per_chip = 0;
  // Hypothesis lanes the solve was priced on (copies of the network working at once).
  int lanes = 1;
  // Jobs that shared the chip in this run (the daemon packs small ones); static energy is this
  // job's share.
  int jobs_on_chip = 1;
  int64_t time_steps = 0;
  double chip_time_s = 0;
  double dynamic_energy_j = 0;  // event energy
  double static_energy_j = 0;   // static power x chip_time_s
  double dynamic_power_w = 0;   // dynamic_energy_j / chip_time_s (0 when that is 0)
  // Times the integer datapath clipped or wrapped (state saturations, accumulator wraps,
  // weight clips).
  int64_t saturations = 0;
  int64_t wraps = 0;
  int64_t weight_clips = 0;
  // Breakdown for reports, not on the wire: the time steps' barriers (included in
  // chip_time_s) and the tile hops travelled by all spikes.
  double barrier_time_s = 0;
  double tile_hops = 0;
};

}  // namespace neuropose::cost
