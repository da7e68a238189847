// The objects SPose models are trained on, evaluated with and served for, by name. A model
// records its object's name and, for objects read from the reference data, the file they come
// from; nothing is copied.
//   builtin  the simulator's built-in spacecraft (sim/default_scene.h): needs no file
//   fresh    FRESH's spacecraft mock-up (millimetres): mesh, 18 landmarks, camera (800 x 720)
//            and annotated attitudes from its annotation file
//   mustard  the YCB mustard bottle (.obj, metres) seen by E-POSE's DAVIS346 (with its
//            distortion); two-fold symmetric about its long axis in shape, so 24 landmarks
//            by farthest-point sampling closed under that symmetry (objects/symmetry.h)
// The motion each is simulated with lives with the simulator (sim/object_catalog.h).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "objects/camera.h"
#include "objects/symmetry.h"
#include "objects/triangle_mesh.h"

namespace neuropose::objects {

std::vector<std::string> ObjectNames();

// The reference data directory: $NEUROPOSE_SHARED_DATA when set; for a binary in the build
// tree, the source tree's ../shared/data as configured at build time; for an installed one,
// PREFIX/share/neuropose/data (not shipped: put it there or set the variable). May not exist.
std::string SharedDataDirectory();
// The file `name` is read from, relative to SharedDataDirectory() ("" for builtin).
std::string DatasetFileOf(const std::string& name);

// An object read from the reference data.
struct ReferenceObject {
  std::string name;         // fresh or mustard
  std::string description;  // what a model trained on it says it is
  std::string dataset;      // the file read
  TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;  // object frame, the mesh's unit
  Camera camera;
  // The attitudes (object to camera) the file annotates: FRESH's; empty for mustard.
  std::vector<Eigen::Matrix3d> annotated_attitudes;
  ObjectSymmetry symmetry;  // of the shape; the landmarks are closed under it
};

// The symmetry of `name`'s shape as the catalog declares it (kNone with its reason for builtin
// and fresh). The mesh is needed for the centre of mustard's axis.
ObjectSymmetry SymmetryOf(const std::string& name, const TriangleMesh& mesh);

// `dataset` "" means SharedDataDirectory() / DatasetFileOf(name). INVALID_ARGUMENT for a name
// not read from reference data; NOT_FOUND naming the file and how to pass another when the
// file is missing; the file's own parse errors otherwise.
absl::StatusOr<ReferenceObject> LoadReferenceObject(const std::string& name,
                                                    const std::string& dataset = "");

// The rule the mustard landmarks follow: greedy farthest-point sampling of the mesh's vertices,
// starting from the vertex farthest from their centroid, each next one the vertex farthest from
// all chosen so far (ties to the lower index). Deterministic; at most vertices.size() points.
std::vector<Eigen::Vector3d> FarthestPointLandmarks(const TriangleMesh& mesh, int count);

}  // namespace neuropose::objects
