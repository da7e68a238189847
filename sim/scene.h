// What a simulation renders: an object mesh with landmarks, seen by a camera along a
// trajectory.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "objects/camera.h"
#include "objects/triangle_mesh.h"
#include "sim/pose_trajectory.h"

namespace neuropose::sim {

struct Scene {
  objects::TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;  // object frame, the mesh's unit
  objects::Camera camera;
  PoseTrajectory trajectory;
};

}  // namespace neuropose::sim
