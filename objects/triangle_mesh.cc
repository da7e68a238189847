#include "objects/triangle_mesh.h"

#include <charconv>
#include <cmath>
#include <limits>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "base/status_macros.h"
#include "io/json_numbers.h"
#include "io/text_file.h"

namespace neuropose::objects {
namespace {

// A field quoted in an error, cut short: a bad line may be megabytes long.
std::string Excerpt(absl::string_view field) {
  constexpr size_t kMax = 40;
  return field.size() <= kMax
             ? std::string(field)
             : absl::StrCat(field.substr(0, kMax), "... (", field.size(), " bytes)");
}

// Adds the fan of `corners` (vertex indices, already 0-based and checked) to the mesh.
void AddPolygon(const std::vector<int>& corners, TriangleMesh& mesh) {
  for (size_t i = 1; i + 1 < corners.size(); ++i) {
    mesh.triangles.push_back({corners[0], corners[i], corners[i + 1]});
  }
}

absl::Status CheckNonEmpty(const TriangleMesh& mesh, absl::string_view what) {
  if (mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " has no faces"));
  }
  return absl::OkStatus();
}

// An OBJ corner "i", "i/t", "i//n" or "i/t/n" to a 0-based vertex index.
absl::StatusOr<int> ObjCorner(absl::string_view corner, int vertex_count) {
  const absl::string_view index_text = corner.substr(0, corner.find('/'));
  int index = 0;
  if (!absl::SimpleAtoi(index_text, &index) || index == 0) {
    return absl::InvalidArgumentError(absl::StrCat("bad face corner '", Excerpt(corner), "'"));
  }
  const int zero_based = index > 0 ? index - 1 : vertex_count + index;
  if (zero_based < 0 || zero_based >= vertex_count) {
    return absl::InvalidArgumentError(absl::StrCat("face corner ", index, " refers to none of the ",
                                                   vertex_count, " vertices defined so far"));
  }
  return zero_based;
}

}  // namespace

absl::StatusOr<TriangleMesh> ParseObj(absl::string_view text) {
  TriangleMesh mesh;
  int line_number = 0;
  std::vector<int> corners;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line.substr(0, line.find('#')));
    if (line.empty()) continue;
    std::vector<absl::string_view> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const auto error = [&](absl::string_view why) {
      return absl::InvalidArgumentError(absl::StrCat("OBJ line ", line_number, ": ", why));
    };
    if (fields[0] == "v") {
      if (fields.size() < 4) return error("a vertex needs x y z");
      Eigen::Vector3d v;
      for (int i = 0; i < 3; ++i) {
        if (!absl::SimpleAtod(fields[static_cast<size_t>(i) + 1], &v[i]) || !std::isfinite(v[i])) {
          return error(
              absl::StrCat("bad coordinate '", Excerpt(fields[static_cast<size_t>(i) + 1]), "'"));
        }
      }
      if (mesh.vertices.size() >= static_cast<size_t>(std::numeric_limits<int>::max())) {
        return error("too many vertices");
      }
      mesh.vertices.push_back(v);
    } else if (fields[0] == "f") {
      if (fields.size() < 4) return error("a face needs at least 3 corners");
      corners.clear();
      for (size_t i = 1; i < fields.size(); ++i) {
        absl::StatusOr<int> corner = ObjCorner(fields[i], static_cast<int>(mesh.vertices.size()));
        if (!corner.ok()) return error(corner.status().message());
        corners.push_back(*corner);
      }
      AddPolygon(corners, mesh);
    }
  }
  RETURN_IF_ERROR(CheckNonEmpty(mesh, "the OBJ mesh"));
  return mesh;
}

absl::StatusOr<TriangleMesh> MeshFromFreshJson(const nlohmann::json& doc) {
  if (!doc.is_object() || !doc.contains("wireframe_points") || !doc.contains("wireframe_faces")) {
    return absl::InvalidArgumentError(
        "a FRESH mesh needs \"wireframe_points\" and \"wireframe_faces\"");
  }
  ASSIGN_OR_RETURN(Eigen::MatrixXd points,
                   io::ReadNumberRows(doc["wireframe_points"], "wireframe_points", -1, 3));
  TriangleMesh mesh;
  for (Eigen::Index i = 0; i < points.rows(); ++i) mesh.vertices.push_back(points.row(i));
  const nlohmann::json& faces = doc["wireframe_faces"];
  if (!faces.is_array()) return absl::InvalidArgumentError("wireframe_faces must be an array");
  const int vertex_count = static_cast<int>(mesh.vertices.size());
  std::vector<int> corners;
  for (size_t f = 0; f < faces.size(); ++f) {
    const nlohmann::json& face = faces[f];
    if (!face.is_array() || face.size() < 3) {
      return absl::InvalidArgumentError(
          absl::StrCat("wireframe_faces[", f, "] must list at least 3 vertex indices"));
    }
    corners.clear();
    for (const nlohmann::json& index : face) {
      if (!index.is_number_integer() || index.get<int64_t>() < 0 ||
          index.get<int64_t>() >= vertex_count) {
        return absl::InvalidArgumentError(absl::StrCat(
            "wireframe_faces[", f, "] has an index outside the ", vertex_count, " points"));
      }
      corners.push_back(index.get<int>());
    }
    AddPolygon(corners, mesh);
  }
  RETURN_IF_ERROR(CheckNonEmpty(mesh, "the FRESH mesh"));
  return mesh;
}

absl::StatusOr<TriangleMesh> LoadMesh(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, io::ReadTextFile(path));
  absl::StatusOr<TriangleMesh> mesh;
  const std::string lower = absl::AsciiStrToLower(path);
  if (absl::EndsWith(lower, ".obj")) {
    mesh = ParseObj(text);
  } else if (absl::EndsWith(lower, ".json")) {
    const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not JSON"));
    mesh = MeshFromFreshJson(doc);
  } else {
    return absl::InvalidArgumentError(absl::StrCat(path, ": a mesh must be .obj or FRESH .json"));
  }
  if (!mesh.ok()) {
    return absl::Status(mesh.status().code(), absl::StrCat(path, ": ", mesh.status().message()));
  }
  return mesh;
}

std::array<Eigen::Vector3d, 2> Bounds(const TriangleMesh& mesh) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return {lo, hi};
}

Eigen::Vector3d VertexCentroid(const TriangleMesh& mesh) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  if (mesh.vertices.empty()) return centroid;
  for (const Eigen::Vector3d& v : mesh.vertices) centroid += v;
  return centroid / static_cast<double>(mesh.vertices.size());
}

size_t FarthestVertexFrom(const TriangleMesh& mesh, const Eigen::Vector3d& point) {
  const std::vector<Eigen::Vector3d>& v = mesh.vertices;
  size_t farthest = 0;
  for (size_t i = 1; i < v.size(); ++i) {
    if ((v[i] - point).squaredNorm() > (v[farthest] - point).squaredNorm()) farthest = i;
  }
  return farthest;
}

}  // namespace neuropose::objects
