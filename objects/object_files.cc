#include "objects/object_files.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/problem_validation.h"
#include "io/json_numbers.h"
#include "io/text_file.h"

namespace neuropose::objects {
namespace {

absl::StatusOr<nlohmann::json> LoadJson(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, io::ReadTextFile(path));
  nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not JSON"));
  return doc;
}

template <typename T>
absl::StatusOr<T> Named(const std::string& path, absl::StatusOr<T> value) {
  if (value.ok()) return value;
  return absl::Status(value.status().code(), absl::StrCat(path, ": ", value.status().message()));
}

absl::StatusOr<int> SensorSide(const nlohmann::json& doc, const char* field) {
  if (!doc.contains(field) || !doc[field].is_number_integer()) {
    return absl::InvalidArgumentError(absl::StrCat("\"", field, "\" must be an integer"));
  }
  const int64_t side = doc[field].get<int64_t>();
  if (side < 1 || side > kMaxSensorSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("\"", field, "\" must be in [1, ", kMaxSensorSide, "], not ", side));
  }
  return static_cast<int>(side);
}

}  // namespace

absl::StatusOr<Camera> ParseCameraJson(const nlohmann::json& doc) {
  if (!doc.is_object()) return absl::InvalidArgumentError("a camera must be a JSON object");
  Camera camera;
  absl::StatusOr<int> width = SensorSide(doc, "width");
  if (!width.ok()) return width.status();
  absl::StatusOr<int> height = SensorSide(doc, "height");
  if (!height.ok()) return height.status();
  camera.width = *width;
  camera.height = *height;
  absl::StatusOr<Eigen::Matrix3d> K = io::ReadMatrix3(doc, "K");
  if (!K.ok()) return K.status();
  camera.intrinsics.K = *K;
  if (doc.contains("dist") && !doc["dist"].is_null()) {
    const nlohmann::json& dist = doc["dist"];
    if (!dist.is_array()) return absl::InvalidArgumentError("\"dist\" must be an array");
    for (const nlohmann::json& c : dist) {
      if (!c.is_number()) return absl::InvalidArgumentError("\"dist\" must hold numbers");
      camera.intrinsics.distortion.push_back(c.get<double>());
    }
  }
  // The same camera rules as a PnP problem's (K's shape, OpenCV's distortion lengths).
  RETURN_IF_ERROR(geometry::ValidateCamera(camera.intrinsics));
  std::vector<double>& dist = camera.intrinsics.distortion;
  if (std::all_of(dist.begin(), dist.end(), [](double c) { return c == 0; })) dist.clear();
  return camera;
}

absl::StatusOr<std::vector<Eigen::Vector3d>> ParseLandmarksJson(const nlohmann::json& doc) {
  const char* field = nullptr;
  if (doc.is_object() && doc.contains("points3d")) field = "points3d";
  if (doc.is_object() && field == nullptr && doc.contains("landmarks_3d")) field = "landmarks_3d";
  if (field == nullptr) {
    return absl::InvalidArgumentError(
        "landmarks must be {\"points3d\": [[X,Y,Z],...]} or a FRESH file (\"landmarks_3d\")");
  }
  ASSIGN_OR_RETURN(Eigen::MatrixXd rows, io::ReadNumberRows(doc[field], field, -1, 3));
  std::vector<Eigen::Vector3d> points;
  for (Eigen::Index i = 0; i < rows.rows(); ++i) points.push_back(rows.row(i));
  return points;
}

absl::StatusOr<Camera> LoadCamera(const std::string& path) {
  ASSIGN_OR_RETURN(nlohmann::json doc, LoadJson(path));
  return Named(path, ParseCameraJson(doc));
}

absl::StatusOr<std::vector<Eigen::Vector3d>> LoadLandmarks(const std::string& path) {
  ASSIGN_OR_RETURN(nlohmann::json doc, LoadJson(path));
  return Named(path, ParseLandmarksJson(doc));
}

}  // namespace neuropose::objects
