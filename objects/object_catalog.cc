#include "objects/object_catalog.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <limits>

#include <Eigen/SVD>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "base/install_layout.h"
#include "base/status_macros.h"
#include "io/text_file.h"
#include "objects/object_files.h"

namespace neuropose::objects {
namespace {

constexpr int kMustardLandmarks = 24;  // 12 pairs under its turn by 180°

// The nearest rotation (the annotations store float poses).
Eigen::Matrix3d Orthonormalized(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d flip = Eigen::Matrix3d::Identity();
    flip(2, 2) = -1;
    r = svd.matrixU() * flip * svd.matrixV().transpose();
  }
  return r;
}

absl::Status Bad(const std::string& path, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(path, ": ", what));
}

absl::StatusOr<ReferenceObject> LoadFresh(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, io::ReadTextFile(path));
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return Bad(path, "not a JSON object");
  ReferenceObject object;
  absl::StatusOr<TriangleMesh> mesh = MeshFromFreshJson(doc);
  if (!mesh.ok()) return Bad(path, mesh.status().message());
  absl::StatusOr<std::vector<Eigen::Vector3d>> landmarks = ParseLandmarksJson(doc);
  if (!landmarks.ok()) return Bad(path, landmarks.status().message());
  // The rectified event camera: K from the file, the sensor size from the dataset's paper.
  nlohmann::json camera = {{"width", 800}, {"height", 720}};
  if (doc.contains("intrinsics")) camera["K"] = doc["intrinsics"];
  absl::StatusOr<Camera> parsed = ParseCameraJson(camera);
  if (!parsed.ok()) return Bad(path, absl::StrCat("intrinsics: ", parsed.status().message()));
  const auto annotations = doc.find("annotations");
  if (annotations == doc.end() || !annotations->is_array() || annotations->empty()) {
    return Bad(path, "no \"annotations\"");
  }
  for (size_t i = 0; i < annotations->size(); ++i) {
    const nlohmann::json& pose = (*annotations)[i].value("pose", nlohmann::json());
    Eigen::Matrix3d r;
    bool ok = pose.is_array() && pose.size() >= 3;
    for (int row = 0; ok && row < 3; ++row) {
      ok = pose[row].is_array() && pose[row].size() >= 3;
      for (int col = 0; ok && col < 3; ++col) {
        ok = pose[row][col].is_number();
        if (ok) r(row, col) = pose[row][col].get<double>();
      }
    }
    if (!ok || !r.allFinite()) return Bad(path, absl::StrCat("annotations[", i, "].pose"));
    object.annotated_attitudes.push_back(Orthonormalized(r));
  }
  object.name = "fresh";
  object.description = "FRESH spacecraft mock-up (satty-4-far annotations)";
  object.dataset = path;
  object.mesh = *std::move(mesh);
  object.landmarks = *std::move(landmarks);
  object.camera = *parsed;
  object.symmetry = SymmetryOf("fresh", object.mesh);
  return object;
}

absl::StatusOr<ReferenceObject> LoadMustard(const std::string& path) {
  absl::StatusOr<TriangleMesh> mesh = LoadMesh(path);
  if (!mesh.ok()) return mesh.status();
  ReferenceObject object;
  object.name = "mustard";
  object.description = "YCB mustard bottle (google_16k mesh), E-POSE's DAVIS346";
  object.dataset = path;
  object.camera.width = 346;
  object.camera.height = 260;
  // ../shared/data/README.md (E-POSE's calibration).
  object.camera.intrinsics.K << 292.52, 0, 172.61, 0, 293.19, 130.125, 0, 0, 1;
  object.camera.intrinsics.distortion = {-0.362, 0.115, 0.00096, 4.6e-6, 0.130};
  object.symmetry = SymmetryOf("mustard", *mesh);
  object.landmarks = SymmetricFarthestPointLandmarks(*mesh, kMustardLandmarks, object.symmetry);
  object.mesh = *std::move(mesh);
  return object;
}

}  // namespace

std::vector<std::string> ObjectNames() { return {"builtin", "fresh", "mustard"}; }

std::string SharedDataDirectory() {
  if (const char* env = std::getenv("NEUROPOSE_SHARED_DATA"); env != nullptr && *env != '\0') {
    return env;
  }
  // An installed binary has no source tree beside it: the data is configured or absent.
  if (const auto installed = base::InstalledDataDirectory()) return (*installed / "data").string();
  return NEUROPOSE_SHARED_DATA_DIR;
}

std::string DatasetFileOf(const std::string& name) {
  if (name == "fresh") return "fresh/satty-4-far.json";
  if (name == "mustard") return "meshes/mustard_bottle.obj";
  return "";
}

absl::StatusOr<ReferenceObject> LoadReferenceObject(const std::string& name,
                                                    const std::string& dataset) {
  if (name != "fresh" && name != "mustard") {
    return absl::InvalidArgumentError(
        absl::StrCat("object '", name, "' is not read from reference data (fresh, mustard)"));
  }
  const std::string path =
      dataset.empty()
          ? (std::filesystem::path(SharedDataDirectory()) / DatasetFileOf(name)).string()
          : dataset;
  std::error_code error;
  if (!std::filesystem::exists(path, error)) {
    return absl::NotFoundError(absl::StrCat("object ", name, " needs ", path,
                                            " (the reference data, not shipped): pass "
                                            "--dataset PATH or set NEUROPOSE_SHARED_DATA"));
  }
  return name == "fresh" ? LoadFresh(path) : LoadMustard(path);
}

ObjectSymmetry SymmetryOf(const std::string& name, const TriangleMesh& mesh) {
  ObjectSymmetry symmetry;
  if (name == "mustard") {
    // Measured on the google_16k mesh (tests/object_symmetry_test.cc): turned by 180° about the
    // vertical axis through the vertex centroid, no vertex lies farther than 5.3 mm from one of
    // the unturned mesh (2.5% of its 208 mm diameter; a turn by 10° gives 5.9 mm, the vertex
    // spacing), while 90° gives 24 mm and 180° about a horizontal axis 29 mm.
    const Eigen::Vector3d centroid = VertexCentroid(mesh);
    symmetry.kind = ObjectSymmetry::Kind::kDiscrete;
    symmetry.order = 2;
    symmetry.axis = Eigen::Vector3d::UnitZ();
    symmetry.centre = Eigen::Vector3d(centroid.x(), centroid.y(), 0);
    symmetry.reason =
        "found from the mesh: a turn by 180 deg about the long axis moves no vertex more than "
        "2.5% of the diameter from the surface (the label that tells front from back is "
        "texture, which the simulator does not render)";
  } else if (name == "fresh") {
    symmetry.reason =
        "none: every turn by 180 deg about a principal axis moves vertices by more than 10% of "
        "the diameter (tests/object_symmetry_test.cc)";
  } else {
    symmetry.reason = "none: the built-in spacecraft's antenna breaks its panels' symmetry";
  }
  return symmetry;
}

std::vector<Eigen::Vector3d> FarthestPointLandmarks(const TriangleMesh& mesh, int count) {
  const std::vector<Eigen::Vector3d>& v = mesh.vertices;
  std::vector<Eigen::Vector3d> chosen;
  if (v.empty() || count <= 0) return chosen;
  const size_t first = FarthestVertexFrom(mesh, VertexCentroid(mesh));
  // distance[i]: vertex i's squared distance to the nearest chosen vertex.
  std::vector<double> distance(v.size(), std::numeric_limits<double>::infinity());
  for (size_t next = first; static_cast<int>(chosen.size()) < count;) {
    chosen.push_back(v[next]);
    for (size_t i = 0; i < v.size(); ++i) {
      distance[i] = std::min(distance[i], (v[i] - v[next]).squaredNorm());
    }
    next = 0;
    for (size_t i = 1; i < v.size(); ++i) {
      if (distance[i] > distance[next]) next = i;
    }
    if (distance[next] <= 0) break;  // every distinct vertex chosen
  }
  return chosen;
}

}  // namespace neuropose::objects
