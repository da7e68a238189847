// PnP instances with known ground truth: the paper's validation protocol (Sec. "Correctness of
// NeuroPnP"): exact 2D projections perturbed by Gaussian noise sigma_in, then eta% of the points
// displaced by (m cos phi, m sin phi), m uniform in [m_min, m_max], phi uniform in [0, 2 pi).
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "geometry/types.h"

namespace neuropose::eval {

// An object to pose: its landmarks, a camera, and poses it is seen from.
struct ObjectScene {
  std::string name;
  geometry::CameraIntrinsics camera;
  int image_width = 0;
  int image_height = 0;
  std::vector<Eigen::Vector3d> landmarks;
  // Ground-truth poses the instances are drawn at (object -> camera).
  std::vector<geometry::Pose> poses;
  // Exact projections of the landmarks for each pose, when the source gives them.
  std::vector<std::vector<Eigen::Vector2d>> keypoints;
  // Unit of the landmarks and translations ("m", "mm"); labels translation errors in reports.
  std::string length_unit;
};

// The paper's two perturbation settings.
struct NoiseSetting {
  std::string name;
  double sigma_px = 1.0;
  double outlier_min_px = 3.0;
  double outlier_max_px = 10.0;
  // Inlier threshold shared by every method (the paper tunes one per input; we use 3 sigma).
  double threshold_px = 3.0;
};
NoiseSetting EposeSetting();  // sigma 1, m in [3, 10]
NoiseSetting FreshSetting();  // sigma 3, m in [10, 50]

struct PnPInstance {
  geometry::PnPProblem problem;
  geometry::Pose truth;
  std::vector<bool> is_outlier;
};

// Perturbs exact keypoints: noise on every point, then round(eta * N) distinct outliers.
PnPInstance PerturbInstance(const geometry::CameraIntrinsics& camera,
                            const std::vector<Eigen::Vector3d>& landmarks,
                            const std::vector<Eigen::Vector2d>& exact_keypoints,
                            const geometry::Pose& truth, const NoiseSetting& setting,
                            double outlier_ratio, std::mt19937_64& rng);

// A random pose that puts an object of the given radius (centred at the origin) in front of a
// camera, seen whole: random rotation, distance chosen so the object spans ~1/3 of the image.
geometry::Pose RandomViewingPose(const geometry::CameraIntrinsics& camera, int width, int height,
                                 double object_radius, std::mt19937_64& rng);

// The benchmarks' instances: N random landmarks in a 1 m cube seen by a 640x480 camera
// (f = 800 px), 1 px noise, outliers of 10-50 px (30% unless told), 3 px threshold; `count` of
// them.
std::vector<PnPInstance> RandomCubeInstances(int n, int count, uint64_t seed,
                                             double outlier_ratio = 0.3);

// Built-in objects, no files needed:
//  "epose-bottle": 25 landmarks on a 0.19 m bottle-like shape, E-POSE's DAVIS346 camera.
//  "fresh-satellite": 18 landmarks on a 1 m box-and-panels shape, FRESH's event camera.
// Each with `poses` random viewing poses drawn from `seed`.
ObjectScene BuiltinScene(const std::string& name, int poses, uint64_t seed);
std::vector<std::string> BuiltinSceneNames();

}  // namespace neuropose::eval
