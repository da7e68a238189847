#include "sim/default_scene.h"

#include <cmath>

#include <Eigen/Geometry>

namespace neuropose::sim {
namespace {

// A box's 8 corners and 12 triangles, appended to the mesh.
void AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, objects::TriangleMesh& mesh,
            std::vector<Eigen::Vector3d>* corners) {
  const int base = static_cast<int>(mesh.vertices.size());
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d v((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                            (i & 4) ? hi.z() : lo.z());
    mesh.vertices.push_back(v);
    if (corners != nullptr) corners->push_back(v);
  }
  // Faces as corner-index quads (bit 0: x, bit 1: y, bit 2: z).
  static constexpr int kQuads[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                                       {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (const auto& q : kQuads) {
    mesh.triangles.push_back({base + q[0], base + q[1], base + q[2]});
    mesh.triangles.push_back({base + q[0], base + q[2], base + q[3]});
  }
}

}  // namespace

Scene DefaultScene() {
  objects::TriangleMesh mesh;
  std::vector<Eigen::Vector3d> landmarks;
  AddBox({-0.5, -0.4, -0.6}, {0.5, 0.4, 0.6}, mesh, &landmarks);
  // Solar panels: thin plates on booms left and right of the body.
  std::vector<Eigen::Vector3d> panel;
  // Unequal panels and an antenna on one side: no symmetry maps the landmarks onto each other,
  // so a landmark regressor can tell them apart.
  for (const double side : {-1.0, 1.0}) {
    panel.clear();
    const double inner = side * 0.65, outer = side * (side < 0 ? 1.3 : 1.7);
    AddBox({std::min(inner, outer), -0.35, -0.02}, {std::max(inner, outer), 0.35, 0.02}, mesh,
           &panel);
    // The outer edge's 4 corners.
    for (const Eigen::Vector3d& v : panel) {
      if (std::abs(v.x()) > 1.0) landmarks.push_back(v);
    }
    AddBox({std::min(side * 0.5, inner), -0.04, -0.04}, {std::max(side * 0.5, inner), 0.04, 0.04},
           mesh, nullptr);
  }

  // An antenna mast on the -y face, off-centre towards +z, with a dish at its tip.
  AddBox({-0.04, -1.1, 0.3}, {0.04, -0.4, 0.38}, mesh, nullptr);
  AddBox({-0.25, -1.14, 0.09}, {0.25, -1.1, 0.59}, mesh, nullptr);
  landmarks.emplace_back(0.0, -1.14, 0.34);  // the dish's centre

  objects::Camera camera;
  camera.width = 346;
  camera.height = 260;
  camera.intrinsics.K << 292.52, 0, 172.61, 0, 293.19, 130.125, 0, 0, 1;

  // Tumbling about a tilted axis at 90 deg/s while approaching from 6 m to 5 m.
  std::vector<PoseKeyframe> keyframes;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1.0, 0.2).normalized();
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()).toRotationMatrix();
  for (int k = 0; k <= 10; ++k) {
    const double s = k / 10.0;
    PoseKeyframe keyframe;
    keyframe.t_us = k * 100'000;
    keyframe.pose.R = Eigen::AngleAxisd(s * M_PI / 2, axis).toRotationMatrix() * tilt;
    keyframe.pose.t = Eigen::Vector3d(0.3 * std::sin(2 * s), -0.15 + 0.3 * s, 6.0 - s);
    keyframes.push_back(keyframe);
  }
  absl::StatusOr<PoseTrajectory> trajectory = PoseTrajectory::Create(std::move(keyframes));
  return Scene{std::move(mesh), std::move(landmarks), camera, *std::move(trajectory)};
}

}  // namespace neuropose::sim
