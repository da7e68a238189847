// The objects of objects/object_catalog.h as the simulator sees them: each with its operating
// envelopes, the pose distributions (attitudes, distances, motion) that its models are trained
// and evaluated on. The first envelope of each object is its default.
//   builtin  any-attitude: all of SO(3) at 4.5-7 m (the built-in scene's camera)
//   fresh    fresh-annotated: within 30° of one of FRESH's annotated attitudes, 600-750 mm
//            (the file's poses are at 673 mm), up to 1 rad/s; any-attitude at the same depths
//   mustard  epose-like: standing upright within 25°, any yaw, 0.38-0.55 m, turning at
//            20-40°/s (E-POSE moves its DAVIS346 with a robot arm around objects standing on
//            a table); any-attitude: all of SO(3) at 0.35-0.6 m
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "objects/camera.h"
#include "objects/symmetry.h"
#include "objects/triangle_mesh.h"
#include "sim/random_trajectory.h"
#include "sim/scene.h"

namespace neuropose::sim {

// One operating envelope: a name, what it is, where its numbers come from, and the random
// motion that draws its trajectories.
struct OperatingEnvelope {
  std::string name;
  std::string description;
  std::string source;
  RandomMotionOptions motion;
};

// {"name", "description", "source", "depth": [min, max], "angular_rate_rad_s": [min, max],
// "max_speed", and "attitudes": "uniform" | "annotated" (with "spread_deg") | "upright" (with
// "upright_axis", "max_tilt_deg")}: what a model file records of the envelope it was trained on.
nlohmann::json EnvelopeToJson(const OperatingEnvelope& envelope);

struct SimObject {
  std::string name;         // builtin, fresh or mustard
  std::string description;  // what a model trained on it says it is
  std::string dataset;      // the file read ("" for builtin)
  objects::TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;  // object frame, the mesh's unit
  objects::Camera camera;
  objects::ObjectSymmetry symmetry;
  OperatingEnvelope envelope;  // the one LoadSimObject selected
  RandomMotionOptions motion;  // envelope.motion

  Scene Along(PoseTrajectory trajectory) const {
    return Scene{mesh, landmarks, camera, std::move(trajectory)};
  }
};

// The names of `object`'s envelopes, the default first.
std::vector<std::string> EnvelopeNames(const std::string& object);

// `dataset` "" means the reference data's file (objects::LoadReferenceObject); `envelope` ""
// the object's default. INVALID_ARGUMENT for an unknown object or envelope (naming the known
// ones); NOT_FOUND naming the file and how to pass another when it is missing.
absl::StatusOr<SimObject> LoadSimObject(const std::string& name, const std::string& dataset = "",
                                        const std::string& envelope = "");

}  // namespace neuropose::sim
