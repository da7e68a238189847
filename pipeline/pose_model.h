// A served SPose model: the network and what turns its landmarks into a pose (the camera it
// was trained for and the landmarks' 3D coordinates), read from a model directory
// (spose/model_file.h) whose metadata holds
//   "camera": the camera file shape (objects/object_files.h: width, height, K, optional dist),
//   "points3d": [[X, Y, Z], ...]   one per landmark, in the object's frame and unit, or, for an
//               object of the reference data, "dataset": its file relative to the shared data
//               directory (objects/object_catalog.h), which the landmarks are read from,
//   "scene": the object's name in objects/object_catalog.h (optional: builtin),
//   "frame_us": γ of the training stacks (optional: the paper's 10 ms),
//   "object": "what the model was trained on" (optional).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "spose/model_file.h"

namespace neuropose::pipeline {

struct PoseModel {
  std::string name;               // as served and reported, e.g. "builtin"
  std::string directory;          // where it was read from
  std::string object;             // the metadata's "object", or empty
  std::string scene = "builtin";  // objects/object_catalog.h's name of the object
  std::string dataset;            // the reference file the landmarks were read from, or empty
  // The operating envelope it was trained on (sim/object_catalog.h), the metadata's
  // "envelope"."name"; empty for a model that predates envelopes.
  std::string envelope;
  std::string envelope_description;  // its "description", or empty
  spose::SPoseModel spose;
  geometry::CameraIntrinsics camera;
  int sensor_width = 0, sensor_height = 0;
  int64_t frame_us = 10'000;              // γ: the stacks it takes are J frames of this
  std::vector<Eigen::Vector3d> points3d;  // landmark i's object coordinates
};

// Reads `directory` (spose::LoadModel) and checks the metadata above against the network: one
// 3D point per landmark, a sensor that the network's input covers. `dataset`, when not empty,
// replaces the default path of a model's reference file. NOT_FOUND when the model is missing,
// FAILED_PRECONDITION naming the file when its reference data is, INVALID_ARGUMENT naming what
// is wrong otherwise.
absl::StatusOr<PoseModel> LoadPoseModel(const std::string& directory, std::string name,
                                        const std::string& dataset = "");

// The models directory: $NEUROPOSE_MODELS_DIR when set; for a binary in the build tree, the
// source tree's models/ as configured at build time; for any other copy (installed),
// PREFIX/share/neuropose/models beside its PREFIX/bin.
std::string DefaultModelsDirectory();

// A model by name (a directory under `models_directory`) or by path (a name with a '/').
absl::StatusOr<PoseModel> FindPoseModel(const std::string& name_or_path,
                                        const std::string& models_directory,
                                        const std::string& dataset = "");

// The names of the models under `models_directory` (directories holding a model.json), sorted.
std::vector<std::string> ListPoseModels(const std::string& models_directory);

}  // namespace neuropose::pipeline
