#include "eval/instances.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "geometry/camera.h"

namespace neuropose::eval {
namespace {

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
}

// Box-Muller from our own uniforms, so instances are the same on every standard library.
double Gaussian(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform(rng, 0, 1);
  const double u2 = Uniform(rng, 0, 1);
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
}

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  Eigen::Quaterniond q(Gaussian(rng), Gaussian(rng), Gaussian(rng), Gaussian(rng));
  return q.normalized().toRotationMatrix();
}

geometry::CameraIntrinsics Camera(double fx, double fy, double cx, double cy) {
  geometry::CameraIntrinsics camera;
  camera.K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return camera;
}

// Landmarks on a bottle: a 0.19 m tall body of revolution with a cap, in metres.
std::vector<Eigen::Vector3d> BottleLandmarks() {
  std::vector<Eigen::Vector3d> points;
  const double heights[] = {0.0, 0.06, 0.12, 0.16};
  const double radii[] = {0.045, 0.048, 0.040, 0.020};
  for (int h = 0; h < 4; ++h) {
    for (int k = 0; k < 6; ++k) {
      const double angle = 2 * M_PI * (k + 0.5 * h) / 6;
      points.emplace_back(radii[h] * std::cos(angle), radii[h] * 0.6 * std::sin(angle),
                          heights[h] - 0.095);
    }
  }
  points.emplace_back(0.0, 0.0, 0.19 - 0.095);
  return points;
}

// Landmarks on a satellite: a 0.6 m cube body and two solar panels, in millimetres.
std::vector<Eigen::Vector3d> SatelliteLandmarks() {
  std::vector<Eigen::Vector3d> points;
  for (int sx : {-1, 1}) {
    for (int sy : {-1, 1}) {
      for (int sz : {-1, 1}) points.emplace_back(300.0 * sx, 300.0 * sy, 300.0 * sz);
    }
  }
  for (int side : {-1, 1}) {
    points.emplace_back(side * 400.0, -150.0, 0.0);
    points.emplace_back(side * 400.0, 150.0, 0.0);
    points.emplace_back(side * 1000.0, -150.0, 20.0);
    points.emplace_back(side * 1000.0, 150.0, -20.0);
  }
  points.emplace_back(0.0, 0.0, 450.0);     // antenna tip
  points.emplace_back(0.0, 200.0, -380.0);  // thruster
  return points;
}

}  // namespace

NoiseSetting EposeSetting() { return {"epose", 1.0, 3.0, 10.0, 3.0}; }
NoiseSetting FreshSetting() { return {"fresh", 3.0, 10.0, 50.0, 9.0}; }

PnPInstance PerturbInstance(const geometry::CameraIntrinsics& camera,
                            const std::vector<Eigen::Vector3d>& landmarks,
                            const std::vector<Eigen::Vector2d>& exact_keypoints,
                            const geometry::Pose& truth, const NoiseSetting& setting,
                            double outlier_ratio, std::mt19937_64& rng) {
  const size_t n = landmarks.size();
  PnPInstance instance;
  instance.truth = truth;
  instance.problem.camera = camera;
  instance.problem.points3d = landmarks;
  instance.problem.threshold_px = setting.threshold_px;
  instance.problem.points2d.resize(n);
  for (size_t i = 0; i < n; ++i) {
    instance.problem.points2d[i] =
        exact_keypoints[i] + setting.sigma_px * Eigen::Vector2d(Gaussian(rng), Gaussian(rng));
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  const auto outliers = static_cast<size_t>(std::lround(outlier_ratio * static_cast<double>(n)));
  instance.is_outlier.assign(n, false);
  for (size_t k = 0; k < outliers; ++k) {
    const double m = Uniform(rng, setting.outlier_min_px, setting.outlier_max_px);
    const double phi = Uniform(rng, 0, 2 * M_PI);
    instance.problem.points2d[order[k]] += Eigen::Vector2d(m * std::cos(phi), m * std::sin(phi));
    instance.is_outlier[order[k]] = true;
  }
  return instance;
}

geometry::Pose RandomViewingPose(const geometry::CameraIntrinsics& camera, int width, int height,
                                 double object_radius, std::mt19937_64& rng) {
  const double fx = camera.K(0, 0);
  const double distance = 3.0 * object_radius * fx / std::min(width, height) * 2.0;
  geometry::Pose pose;
  pose.R = RandomRotation(rng);
  // Centre the object somewhere in the middle half of the image.
  const double u = Uniform(rng, 0.25, 0.75) * width, v = Uniform(rng, 0.25, 0.75) * height;
  const Eigen::Vector3d ray = camera.K.inverse() * Eigen::Vector3d(u, v, 1);
  pose.t = distance * ray / ray.z();
  return pose;
}

std::vector<std::string> BuiltinSceneNames() { return {"epose-bottle", "fresh-satellite"}; }

ObjectScene BuiltinScene(const std::string& name, int poses, uint64_t seed) {
  ObjectScene scene;
  scene.name = name;
  double radius = 0;
  if (name == "epose-bottle") {
    scene.camera = Camera(292.52, 293.19, 172.61, 130.125);
    scene.image_width = 346;
    scene.image_height = 260;
    scene.landmarks = BottleLandmarks();
    scene.length_unit = "m";
  } else if (name == "fresh-satellite") {
    scene.camera = Camera(1289.07, 1289.07, 400, 360);
    scene.image_width = 800;
    scene.image_height = 720;
    scene.landmarks = SatelliteLandmarks();
    scene.length_unit = "mm";
  } else {
    throw std::invalid_argument("unknown built-in scene " + name);
  }
  for (const auto& X : scene.landmarks) radius = std::max(radius, X.norm());
  std::mt19937_64 rng(seed);
  for (int k = 0; k < poses; ++k) {
    scene.poses.push_back(
        RandomViewingPose(scene.camera, scene.image_width, scene.image_height, radius, rng));
    scene.keypoints.push_back(
        geometry::ProjectToPixels(scene.camera, scene.poses.back(), scene.landmarks));
  }
  return scene;
}

std::vector<PnPInstance> RandomCubeInstances(int n, int count, uint64_t seed,
                                             double outlier_ratio) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> coordinate(-0.5, 0.5);
  geometry::CameraIntrinsics camera;
  camera.K << 800, 0, 320, 0, 800, 240, 0, 0, 1;
  const NoiseSetting setting{"bench", 1.0, 10.0, 50.0, 3.0};
  std::vector<PnPInstance> instances;
  for (int k = 0; k < count; ++k) {
    std::vector<Eigen::Vector3d> landmarks;
    for (int i = 0; i < n; ++i) {
      landmarks.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
    }
    const geometry::Pose pose = RandomViewingPose(camera, 640, 480, 0.87, rng);
    instances.push_back(PerturbInstance(camera, landmarks,
                                        geometry::ProjectToPixels(camera, pose, landmarks), pose,
                                        setting, outlier_ratio, rng));
  }
  return instances;
}

}  // namespace neuropose::eval
