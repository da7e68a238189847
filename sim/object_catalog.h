// The objects SPose models are trained on and evaluated with, by name, each with the random
// motion its training and held-out trajectories follow. A model records its object's name and,
// for objects read from the reference data, the file they come from; nothing is copied.
//   builtin  the simulator's built-in spacecraft (sim/default_scene.h): needs no file
//   fresh    FRESH's spacecraft mock-up (millimetres): mesh, 18 landmarks, camera (800 x 720)
//            and annotated attitudes from its annotation file; trajectories start within 30° of
//            an annotated attitude, at 600-750 mm (the file's poses are at 673 mm)
//   mustard  the YCB mustard bottle (.obj, metres) seen by E-POSE's DAVIS346 (with its
//            distortion); 25 landmarks by farthest-point sampling of the mesh's vertices;
//            attitudes uniform over SO(3) at 0.35-0.6 m
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "sim/random_trajectory.h"
#include "sim/scene.h"
#include "sim/triangle_mesh.h"

namespace neuropose::sim {

struct SimObject {
  std::string name;         // builtin, fresh or mustard
  std::string description;  // what a model trained on it says it is
  std::string dataset;      // the file read ("" for builtin)
  TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;  // object frame, the mesh's unit
  SimCamera camera;
  RandomMotionOptions motion;

  Scene Along(PoseTrajectory trajectory) const {
    return Scene{mesh, landmarks, camera, std::move(trajectory)};
  }
};

std::vector<std::string> SimObjectNames();

// The reference data directory: $NEUROPOSE_SHARED_DATA when set, else the source tree's
// ../shared/data as configured at build time. May not exist (a user's fresh clone).
std::string SharedDataDirectory();
// The file `name` is read from, relative to SharedDataDirectory() ("" for builtin).
std::string DatasetFileOf(const std::string& name);

// `dataset` "" means SharedDataDirectory() / DatasetFileOf(name). INVALID_ARGUMENT for an
// unknown name; NOT_FOUND naming the file and how to pass another when the file is missing;
// the file's own parse errors otherwise.
absl::StatusOr<SimObject> LoadSimObject(const std::string& name, const std::string& dataset = "");

// The rule the mustard landmarks follow: greedy farthest-point sampling of the mesh's vertices,
// starting from the vertex farthest from their centroid, each next one the vertex farthest from
// all chosen so far (ties to the lower index). Deterministic; at most vertices.size() points.
std::vector<Eigen::Vector3d> FarthestPointLandmarks(const TriangleMesh& mesh, int count);

}  // namespace neuropose::sim
