// The built-in scene `neuropose simulate` uses when given no files: a box-and-panels
// spacecraft (metres) seen by a DAVIS346-sized camera, tumbling and approaching for one second.
#pragma once

#include "sim/scene.h"

namespace neuropose::sim {

// Camera: 346 x 260 with E-POSE's DAVIS346 intrinsics (fx 292.52, fy 293.19, cx 172.61,
// cy 130.125; ../shared/data/README.md), no distortion. Landmarks: the body's 8 corners and the
// 2 x 4 outer corners of the panels. Trajectory: keyframes every 100 ms over 1 s.
Scene DefaultScene();

}  // namespace neuropose::sim
