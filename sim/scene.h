// What a simulation renders: an object mesh with landmarks, seen by a camera along a
// trajectory.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "geometry/types.h"
#include "sim/pose_trajectory.h"
#include "sim/triangle_mesh.h"

namespace neuropose::sim {

// A pinhole camera with its sensor size. Invariant (from ParseCameraJson / the default scene):
// 1 <= width, height <= kMaxSensorSide; K upper triangular with positive focal lengths;
// distortion empty or 4, 5, 8, 12 or 14 finite OpenCV coefficients.
struct SimCamera {
  int width = 0;
  int height = 0;
  geometry::CameraIntrinsics intrinsics;
};
// Prophesee RAW's pixel address range; also keeps a frame buffer within reason.
inline constexpr int kMaxSensorSide = 2048;

struct Scene {
  TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;  // object frame, the mesh's unit
  SimCamera camera;
  PoseTrajectory trajectory;
};

}  // namespace neuropose::sim
