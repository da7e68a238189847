// The objects of objects/object_catalog.h as the simulator sees them: each with the random
// motion its training and held-out trajectories follow.
//   builtin  the built-in scene's camera and object (sim/default_scene.h), all attitudes
//   fresh    trajectories start within 30° of an annotated attitude, at 600-750 mm (the file's
//            poses are at 673 mm)
//   mustard  attitudes uniform over SO(3) at 0.35-0.6 m
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "objects/camera.h"
#include "objects/triangle_mesh.h"
#include "sim/random_trajectory.h"
#include "sim/scene.h"

namespace neuropose::sim {

struct SimObject {
  std::string name;         // builtin, fresh or mustard
  std::string description;  // what a model trained on it says it is
  std::string dataset;      // the file read ("" for builtin)
  objects::TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;  // object frame, the mesh's unit
  objects::Camera camera;
  RandomMotionOptions motion;

  Scene Along(PoseTrajectory trajectory) const {
    return Scene{mesh, landmarks, camera, std::move(trajectory)};
  }
};

// `dataset` "" means the reference data's file (objects::LoadReferenceObject). INVALID_ARGUMENT
// for an unknown name; NOT_FOUND naming the file and how to pass another when it is missing.
absl::StatusOr<SimObject> LoadSimObject(const std::string& name, const std::string& dataset = "");

}  // namespace neuropose::sim
