// The built-in stream of the README's main command: the FRESH-like satellite scene along a
// trajectory, 30% outliers, as a robot would send it frame by frame.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/types.h"

namespace neuropose::cli {

std::vector<geometry::PnPProblem> DemoFrames(int count, uint64_t seed);

}  // namespace neuropose::cli
