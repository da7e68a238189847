// The camera an object is seen by: pinhole intrinsics with OpenCV distortion, and the sensor's
// size in pixels.
#pragma once

#include "geometry/types.h"

namespace neuropose::objects {

// A pinhole camera with its sensor size. Invariant (from ParseCameraJson / the default scene):
// 1 <= width, height <= kMaxSensorSide; K upper triangular with positive focal lengths;
// distortion empty or 4, 5, 8, 12 or 14 finite OpenCV coefficients.
struct Camera {
  int width = 0;
  int height = 0;
  geometry::CameraIntrinsics intrinsics;
};
// Prophesee RAW's pixel address range; also keeps a frame buffer within reason.
inline constexpr int kMaxSensorSide = 2048;

}  // namespace neuropose::objects
