#include "eval/fresh_dataset.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "io/json_numbers.h"

namespace neuropose::eval {
namespace {

using Json = nlohmann::json;
const Json* Member(const Json& object, const char* key) {
  if (!object.is_object()) return nullptr;
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

absl::Status MissingField(const std::string& field) {
  return absl::InvalidArgumentError(absl::StrCat("missing field ", field));
}

absl::StatusOr<geometry::Pose> ReadPose(const Json& value, const std::string& field) {
  ASSIGN_OR_RETURN(Eigen::MatrixXd m, io::ReadNumberRows(value, field, 4, 4));
  geometry::Pose pose;
  pose.R = m.topLeftCorner<3, 3>();
  pose.t = m.topRightCorner<3, 1>();
  const Eigen::Vector4d last = m.row(3).transpose();
  // The file stores float32 rotations, orthonormal to ~1e-7; 1e-4 only rejects non-rotations.
  const double orthonormality =
      (pose.R.transpose() * pose.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if ((last - Eigen::Vector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9 || orthonormality > 1e-4 ||
      pose.R.determinant() <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is not a rigid transform"));
  }
  return pose;
}

absl::StatusOr<ObjectScene> ParseScene(const Json& root, const std::string& name, int max_poses) {
  if (!root.is_object()) return absl::InvalidArgumentError("top level is not a JSON object");
  ObjectScene scene;
  scene.name = name;
  scene.length_unit = "mm";
  scene.image_width = kFreshImageWidth;
  scene.image_height = kFreshImageHeight;

  const Json* landmarks = Member(root, "landmarks_3d");
  if (landmarks == nullptr) return MissingField("landmarks_3d");
  ASSIGN_OR_RETURN(Eigen::MatrixXd points, io::ReadNumberRows(*landmarks, "landmarks_3d", -1, 3));
  if (points.rows() == 0) return absl::InvalidArgumentError("landmarks_3d is empty");
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    scene.landmarks.emplace_back(points.row(i).transpose());
  }

  const Json* intrinsics = Member(root, "intrinsics");
  if (intrinsics == nullptr) return MissingField("intrinsics");
  absl::StatusOr<Eigen::MatrixXd> K = io::ReadNumberRows(*intrinsics, "intrinsics", 3, 3);
  if (!K.ok()) return K.status();
  scene.camera.K = *K;
  if (scene.camera.K(0, 0) <= 0 || scene.camera.K(1, 1) <= 0 || scene.camera.K(2, 2) != 1 ||
      scene.camera.K(1, 0) != 0 || scene.camera.K(2, 0) != 0 || scene.camera.K(2, 1) != 0) {
    return absl::InvalidArgumentError(
        "intrinsics is not a camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0");
  }

  const Json* annotations = Member(root, "annotations");
  if (annotations == nullptr) return MissingField("annotations");
  if (!annotations->is_array() || annotations->empty()) {
    return absl::InvalidArgumentError("annotations is not a non-empty array");
  }
  const int landmark_count = static_cast<int>(scene.landmarks.size());
  std::vector<geometry::Pose> all_poses;
  std::vector<std::vector<Eigen::Vector2d>> all_keypoints;
  for (size_t a = 0; a < annotations->size(); ++a) {
    const Json& annotation = (*annotations)[a];
    const std::string field = absl::StrCat("annotations[", a, "]");
    const Json* pose = Member(annotation, "pose");
    if (pose == nullptr) return MissingField(absl::StrCat(field, ".pose"));
    ASSIGN_OR_RETURN(geometry::Pose parsed, ReadPose(*pose, absl::StrCat(field, ".pose")));
    const Json* keypoints = Member(annotation, "keypoints");
    if (keypoints == nullptr) return MissingField(absl::StrCat(field, ".keypoints"));
    ASSIGN_OR_RETURN(
        Eigen::MatrixXd pixels,
        io::ReadNumberRows(*keypoints, absl::StrCat(field, ".keypoints"), landmark_count, 2));
    all_poses.push_back(parsed);
    auto& frame = all_keypoints.emplace_back();
    for (Eigen::Index i = 0; i < pixels.rows(); ++i) frame.emplace_back(pixels.row(i).transpose());
  }

  const size_t total = all_poses.size();
  const size_t count = std::min(total, static_cast<size_t>(max_poses));
  for (size_t k = 0; k < count; ++k) {
    const size_t frame = k * total / count;
    scene.poses.push_back(all_poses[frame]);
    scene.keypoints.push_back(std::move(all_keypoints[frame]));
  }
  return scene;
}

}  // namespace

absl::StatusOr<ObjectScene> LoadFreshScene(const std::string& path, int max_poses) {
  if (max_poses < 1) {
    return absl::InvalidArgumentError(absl::StrCat("max_poses must be >= 1, got ", max_poses));
  }
  std::error_code error;
  const std::filesystem::path file(path);
  if (!std::filesystem::exists(file, error)) {
    return absl::NotFoundError(absl::StrCat("FRESH file not found: ", path));
  }
  if (!std::filesystem::is_regular_file(file, error)) {
    return absl::InvalidArgumentError(absl::StrCat("FRESH path is not a regular file: ", path));
  }
  std::ifstream stream(file);
  if (!stream) {
    return absl::PermissionDeniedError(absl::StrCat("cannot open FRESH file: ", path));
  }
  try {
    const Json root = Json::parse(stream);
    absl::StatusOr<ObjectScene> scene = ParseScene(root, file.stem().string(), max_poses);
    if (!scene.ok()) {
      return absl::Status(scene.status().code(),
                          absl::StrCat(path, ": ", std::string(scene.status().message())));
    }
    return scene;
  } catch (const Json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not valid JSON: ", e.what()));
  } catch (const std::exception& e) {
    // E.g. std::bad_alloc on a huge file: still a status, never an exception.
    return absl::InternalError(absl::StrCat(path, ": ", e.what()));
  }
}

}  // namespace neuropose::eval
