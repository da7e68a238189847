// Triangle meshes of the objects (rendered by sim/, sampled for landmarks): loaded from Wavefront
// OBJ or from the FRESH dataset's wireframe JSON, in the file's own length unit (FRESH:
// millimetres; YCB: metres).
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace neuropose::objects {

// Invariant (from every loader): at least one triangle, every index in [0, vertices.size()),
// every coordinate finite. Winding is not relied on: the renderer lights both sides.
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;
};

// OBJ text: "v x y z [w]" and "f" lines with 1-based or negative (relative) indices in any of
// the forms i, i/t, i//n, i/t/n; a polygon of n > 3 corners becomes n - 2 triangles (a fan from
// its first corner, right for the convex faces scanners and CAD tools write). Every other
// statement (vt, vn, o, g, s, usemtl, mtllib, ...) is ignored. INVALID_ARGUMENT names the line.
absl::StatusOr<TriangleMesh> ParseObj(absl::string_view text);

// The FRESH JSON ("wireframe_points": [[X,Y,Z],...], "wireframe_faces": polygons as 0-based
// vertex lists), polygons fanned as in ParseObj.
absl::StatusOr<TriangleMesh> MeshFromFreshJson(const nlohmann::json& doc);

// By extension: .obj, or .json (FRESH). The error names the path.
absl::StatusOr<TriangleMesh> LoadMesh(const std::string& path);

// Axis-aligned bounds, [min, max].
std::array<Eigen::Vector3d, 2> Bounds(const TriangleMesh& mesh);

// The mean of the vertices (zero for none).
Eigen::Vector3d VertexCentroid(const TriangleMesh& mesh);
// The index of the vertex farthest from `point`, ties to the lower index; 0 for no vertices.
size_t FarthestVertexFrom(const TriangleMesh& mesh, const Eigen::Vector3d& point);

}  // namespace neuropose::objects
