// The built-in scene `neuropose simulate` uses when given no files: a box-and-panels
// spacecraft with an antenna (metres) seen by a DAVIS346-sized camera, tumbling and approaching for
// one second.
#pragma once

#include "sim/scene.h"

namespace neuropose::sim {

// Camera: 346 x 260 with E-POSE's DAVIS346 intrinsics (fx 292.52, fy 293.19, cx 172.61,
// cy 130.125; ../shared/data/README.md), no distortion. The object has no symmetry (panels of
// 1.3 and 1.7 m, an antenna dish on one side). Landmarks (17): the body's 8 corners, the 2 x 4
// outer corners of the panels and the dish's centre. Trajectory: keyframes every 100 ms over 1 s.
Scene DefaultScene();

}  // namespace neuropose::sim
