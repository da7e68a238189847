// solve_one ADDRESS: asks a neuroposed daemon for the pose of a cube seen by a camera, with
// two of its twelve correspondences wrong, and prints the answer as one JSON line.
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <neuropose/client.h>

namespace {

// The corners and edge midpoints of a 0.2 m cube, 0.8 m in front of the camera and turned.
neuropose::client::Problem CubeProblem() {
  neuropose::client::Problem problem;
  problem.id = "cube";
  problem.K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d t(0.05, -0.02, 0.8);
  for (double x : {-0.1, 0.1}) {
    for (double y : {-0.1, 0.1}) {
      for (double z : {-0.1, 0.1}) problem.points3d.emplace_back(x, y, z);
    }
  }
  problem.points3d.emplace_back(0, -0.1, -0.1);
  problem.points3d.emplace_back(0.1, 0, 0.1);
  problem.points3d.emplace_back(-0.1, 0.1, 0);
  problem.points3d.emplace_back(0, 0.1, 0.1);
  for (const Eigen::Vector3d& X : problem.points3d) {
    const Eigen::Vector3d x = problem.K * (R * X + t);
    problem.points2d.push_back(x.hnormalized());
  }
  problem.points2d[3] += Eigen::Vector2d(80, -60);  // two outliers
  problem.points2d[9] += Eigen::Vector2d(-120, 40);
  problem.threshold_px = 4;
  return problem;
}

std::string Quoted(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) out += c;
  }
  return out + "\"";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: solve_one HOST:PORT\n");
    return 2;
  }
  absl::StatusOr<std::unique_ptr<neuropose::client::Client>> client =
      neuropose::client::Client::Connect({.address = argv[1]});
  if (!client.ok()) {
    std::printf("{\"ok\": false, \"error\": %s}\n",
                Quoted(std::string(client.status().message())).c_str());
    return 2;
  }
  const absl::StatusOr<neuropose::client::Result> result = (*client)->Solve(CubeProblem());
  if (!result.ok()) {
    std::printf("{\"ok\": false, \"code\": %d, \"error\": %s}\n",
                static_cast<int>(result.status().code()),
                Quoted(std::string(result.status().message())).c_str());
    return 1;
  }
  const Eigen::Matrix3d& R = result->rotation;
  const Eigen::Vector3d& t = result->translation;
  std::string inliers;
  for (uint32_t i : result->inliers) inliers += (inliers.empty() ? "" : ", ") + std::to_string(i);
  std::printf(
      "{\"ok\": true, \"backend\": %s, \"R\": [[%.9g, %.9g, %.9g], [%.9g, %.9g, %.9g], [%.9g, "
      "%.9g, %.9g]], \"t\": [%.9g, %.9g, %.9g], \"inliers\": [%s], \"energy_j\": %.6g, "
      "\"energy_source\": %s}\n",
      Quoted(result->backend).c_str(), R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2),
      R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(), t.z(), inliers.c_str(), result->energy.joules,
      Quoted(result->energy.source).c_str());
  return 0;
}
