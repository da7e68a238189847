#include "pipeline/pose_model.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "base/install_layout.h"
#include "base/status_macros.h"
#include "objects/object_catalog.h"
#include "objects/object_files.h"

namespace neuropose::pipeline {
namespace {

absl::Status Invalid(const std::string& directory, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("model ", directory, ": ", what));
}

// The landmarks of a model trained on reference data, from that data's file.
absl::StatusOr<std::vector<Eigen::Vector3d>> LandmarksFromDataset(PoseModel& model,
                                                                  const std::string& dataset) {
  const nlohmann::json& meta = model.spose.metadata;
  const auto file = meta.find("dataset");
  if (!file->is_string() || objects::DatasetFileOf(model.scene).empty()) {
    return Invalid(model.directory,
                   "\"dataset\" must name the file of a \"scene\" read from reference data");
  }
  const std::string path =
      dataset.empty()
          ? (std::filesystem::path(objects::SharedDataDirectory()) / file->get<std::string>())
                .string()
          : dataset;
  absl::StatusOr<objects::ReferenceObject> object = objects::LoadReferenceObject(model.scene, path);
  if (absl::IsNotFound(object.status())) {
    return absl::FailedPreconditionError(
        absl::StrCat("model ", model.name, " reads its landmarks from ", path,
                     ", which is missing (reference data, not shipped): pass --dataset PATH or set "
                     "NEUROPOSE_SHARED_DATA"));
  }
  if (!object.ok()) return Invalid(model.directory, object.status().message());
  model.dataset = path;
  return std::move(object->landmarks);
}

}  // namespace

absl::StatusOr<PoseModel> LoadPoseModel(const std::string& directory, std::string name,
                                        const std::string& dataset) {
  ASSIGN_OR_RETURN(spose::SPoseModel loaded, spose::LoadModel(directory));
  PoseModel model;
  model.name = std::move(name);
  model.directory = directory;
  model.spose = std::move(loaded);
  const nlohmann::json& meta = model.spose.metadata;
  if (auto it = meta.find("object"); it != meta.end() && it->is_string()) model.object = *it;
  if (auto it = meta.find("scene"); it != meta.end()) {
    const std::vector<std::string> names = objects::ObjectNames();
    if (!it->is_string() || std::find(names.begin(), names.end(), *it) == names.end()) {
      return Invalid(directory,
                     absl::StrCat("\"scene\" must be one of ", absl::StrJoin(names, ", ")));
    }
    model.scene = *it;
  }
  if (auto it = meta.find("envelope"); it != meta.end()) {
    const auto envelope_name = it->is_object() ? it->find("name") : it->end();
    if (envelope_name == it->end() || !envelope_name->is_string()) {
      return Invalid(directory, "\"envelope\" must be an object with a string \"name\"");
    }
    model.envelope = *envelope_name;
    if (auto description = it->find("description"); description != it->end()) {
      if (!description->is_string()) {
        return Invalid(directory, "\"envelope\".\"description\" must be a string");
      }
      model.envelope_description = *description;
    }
  }

  if (auto it = meta.find("frame_us"); it != meta.end()) {
    if (!it->is_number_integer() || it->get<int64_t>() <= 0) {
      return Invalid(directory, "\"frame_us\" must be a positive integer");
    }
    model.frame_us = it->get<int64_t>();
  }
  if (!meta.contains("camera")) return Invalid(directory, "metadata has no \"camera\"");
  absl::StatusOr<objects::Camera> camera = objects::ParseCameraJson(meta["camera"]);
  if (!camera.ok()) return Invalid(directory, absl::StrCat("camera: ", camera.status().message()));
  model.sensor_width = camera->width;
  model.sensor_height = camera->height;
  model.camera = camera->intrinsics;
  // The metadata object itself has the landmark file's shape ({"points3d": [...]}).
  absl::StatusOr<std::vector<Eigen::Vector3d>> points;
  if (meta.contains("dataset")) {
    points = LandmarksFromDataset(model, dataset);
    if (!points.ok()) return points.status();
  } else {
    points = objects::ParseLandmarksJson(meta);
  }
  const spose::SPoseNetwork& net = model.spose.network;
  if (!points.ok() || points->size() != static_cast<size_t>(net.heads.landmarks)) {
    return Invalid(directory,
                   absl::StrCat("metadata needs \"points3d\" with one [X, Y, Z] per landmark (",
                                net.heads.landmarks, ")",
                                points.ok() ? "" : absl::StrCat(": ", points.status().message())));
  }
  model.points3d = *std::move(points);
  const int pool = net.input_pool;
  if ((model.sensor_width + pool - 1) / pool != net.input_width ||
      (model.sensor_height + pool - 1) / pool != net.input_height) {
    return Invalid(directory,
                   absl::StrCat("the camera is ", model.sensor_width, "x", model.sensor_height,
                                " but the network takes ", net.input_width, "x", net.input_height,
                                " pooled by ", pool));
  }
  return model;
}

std::string DefaultModelsDirectory() {
  if (const char* env = std::getenv("NEUROPOSE_MODELS_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  if (const auto installed = base::InstalledDataDirectory())
    return (*installed / "models").string();
  return NEUROPOSE_MODELS_DIR;
}

absl::StatusOr<PoseModel> FindPoseModel(const std::string& name_or_path,
                                        const std::string& models_directory,
                                        const std::string& dataset) {
  if (name_or_path.empty()) {
    return absl::InvalidArgumentError("the model name is empty: name one (builtin, fresh, ...)");
  }
  if (name_or_path.find('/') != std::string::npos) {
    std::filesystem::path path = std::filesystem::path(name_or_path).lexically_normal();
    if (path.filename().empty()) path = path.parent_path();  // "models/builtin/"
    return LoadPoseModel(name_or_path, path.filename().string(), dataset);
  }
  const std::string directory = (std::filesystem::path(models_directory) / name_or_path).string();
  std::error_code error;  // an unreadable folder is "no model there", not an exception
  if (!std::filesystem::exists(std::filesystem::path(directory) / "model.json", error)) {
    std::string known;
    for (const std::string& name : ListPoseModels(models_directory)) {
      absl::StrAppend(&known, known.empty() ? "" : ", ", name);
    }
    return absl::NotFoundError(absl::StrCat("no model '", name_or_path, "' in ", models_directory,
                                            known.empty() ? " (none there)" : " (there: ", known,
                                            known.empty() ? "" : ")"));
  }
  return LoadPoseModel(directory, name_or_path, dataset);
}

std::vector<std::string> ListPoseModels(const std::string& models_directory) {
  std::vector<std::string> names;
  // The error_code forms throughout: the range-for's increment would throw on an unreadable
  // entry, and this runs at daemon start-up.
  std::error_code error;
  for (std::filesystem::directory_iterator it(models_directory, error), end; !error && it != end;
       it.increment(error)) {
    std::error_code entry_error;
    if (it->is_directory(entry_error) &&
        std::filesystem::exists(it->path() / "model.json", entry_error)) {
      names.push_back(it->path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace neuropose::pipeline
