// The pixel -> algebraic threshold conversion (neuropnp/network.h): the problem's own depth
// weight against the one of its true pose, per shape, and what the paper network's constant 3/7
// admits instead.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "eval/instances.h"
#include "geometry/camera.h"
#include "geometry/normalization.h"
#include "neuropnp/network.h"
#include "neuropnp/options.h"
#include "test_scenes.h"

namespace neuropose {
namespace {

struct Shape {
  std::string name;
  std::vector<Eigen::Vector3d> points;  // centred near the origin, about 1 unit across
};

std::vector<Shape> Shapes() {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  Shape cloud{"isotropic cloud", {}};
  while (cloud.points.size() < 25) {
    const Eigen::Vector3d p(unit(rng), unit(rng), unit(rng));
    if (p.norm() <= 0.5) cloud.points.push_back(p);
  }
  Shape cube{"cube", {}};
  for (int i = 0; i < 8; ++i) {
    cube.points.emplace_back(i & 1 ? 0.5 : -0.5, i & 2 ? 0.5 : -0.5, i & 4 ? 0.5 : -0.5);
  }
  for (int i = 0; i < 17; ++i) {
    Eigen::Vector3d p(unit(rng), unit(rng), unit(rng));
    p[i % 3] = p[i % 3] < 0 ? -0.5 : 0.5;  // on a face
    cube.points.push_back(p);
  }
  Shape rod{"rod (5:1:1)", {}};
  for (int i = 0; i < 25; ++i) rod.points.emplace_back(unit(rng), 0.2 * unit(rng), 0.2 * unit(rng));
  return {cloud, cube, rod,
          Shape{"satellite", eval::BuiltinScene("fresh-satellite", 1, 1).landmarks},
          Shape{"bottle", eval::BuiltinScene("epose-bottle", 1, 1).landmarks}};
}

// The views' camera: 640 x 480, f 800 px.
geometry::CameraIntrinsics ViewingCamera() {
  geometry::CameraIntrinsics camera;
  camera.K << 800, 0, 320, 0, 800, 240, 0, 0, 1;
  return camera;
}

double Radius(const std::vector<Eigen::Vector3d>& points) {
  double r = 0;
  for (const Eigen::Vector3d& p : points) r = std::max(r, p.norm());
  return r;
}

// mean_i (P'3 . X'_i)^2 / ||P'||^2 of the preconditioned correspondences under the true pose.
double TrueDepthWeightSq(const geometry::NormalizedCorrespondences& data,
                         const geometry::Pose& pose) {
  Eigen::Matrix<double, 3, 4> P;
  P << pose.R, pose.t;  // on K^-1 x, which the image similarity is fitted to
  const Eigen::Matrix<double, 3, 4> Pn =
      data.image_transform.AsMatrix() * P * data.object_transform.AsMatrix().inverse();
  double sum = 0;
  for (const Eigen::Vector3d& X : data.object) {
    sum += std::pow(Pn.row(2).dot(X.homogeneous()), 2);
  }
  return sum / static_cast<double>(data.object.size()) / Pn.squaredNorm();
}

struct Ratios {
  double estimated_median = 0, constant_median = 0;
  double estimated_p90 = 0, estimated_worst = 0;  // |estimate / truth - 1|
};

// Over random viewing poses of a 640 x 480, f 800 px camera, with 1 px noise and `outliers` of
// the points displaced by 10-50 px: estimate / truth and 3/7 / truth.
Ratios Measure(const Shape& shape, double outliers, uint64_t seed) {
  const geometry::CameraIntrinsics camera = ViewingCamera();
  std::mt19937_64 rng(seed);
  const eval::NoiseSetting setting{"test", 1.0, 10.0, 50.0, 3.0};
  std::vector<double> estimated, constant;
  for (int trial = 0; trial < 40; ++trial) {
    const geometry::Pose pose =
        eval::RandomViewingPose(camera, 640, 480, Radius(shape.points), rng);
    const eval::PnPInstance instance = eval::PerturbInstance(
        camera, shape.points, geometry::ProjectToPixels(camera, pose, shape.points), pose, setting,
        outliers, rng);
    const absl::StatusOr<geometry::NormalizedCorrespondences> data =
        geometry::NormalizeCorrespondences(instance.problem);
    EXPECT_TRUE(data.ok()) << data.status();
    if (!data.ok()) continue;
    // The truth is that of the inliers, which a threshold is for.
    geometry::NormalizedCorrespondences inliers = *data;
    inliers.object.clear();
    for (size_t i = 0; i < data->object.size(); ++i) {
      if (!instance.is_outlier[i]) inliers.object.push_back(data->object[i]);
    }
    const double truth = TrueDepthWeightSq(inliers, pose);
    estimated.push_back(neuropnp::EstimateDepthWeightSq(*data) / truth);
    constant.push_back(neuropnp::kTypicalDepthWeightSq / truth);
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  Ratios r;
  if (estimated.empty()) return r;
  r.estimated_median = median(estimated);
  r.constant_median = median(constant);
  std::vector<double> off;
  for (double x : estimated) off.push_back(std::abs(x - 1));
  std::sort(off.begin(), off.end());
  r.estimated_p90 = off[off.size() * 9 / 10];
  r.estimated_worst = off[off.size() - 1];
  return r;
}

TEST(DepthWeight, EstimateMatchesTheTruePoseOnSolidShapes) {
  for (const Shape& shape : Shapes()) {
    const Ratios clean = Measure(shape, 0.0, 11);
    EXPECT_NEAR(clean.estimated_median, 1.0, 0.05) << shape.name;
    EXPECT_LT(clean.estimated_worst, 0.15) << shape.name;
    std::printf("%-16s clean: estimate/truth median %.3f (worst off %.3f), 3/7 / truth %.3f\n",
                shape.name.c_str(), clean.estimated_median, clean.estimated_worst,
                clean.constant_median);
  }
}

TEST(DepthWeight, OutliersNeitherShrinkNorInflateTheEstimate) {
  for (const Shape& shape : Shapes()) {
    const Ratios noisy = Measure(shape, 0.3, 13);
    EXPECT_NEAR(noisy.estimated_median, 1.0, 0.05) << shape.name;
    EXPECT_LT(noisy.estimated_p90, 0.2) << shape.name;
    std::printf("%-16s 30%% outliers: estimate/truth median %.3f (p90 off %.3f, worst %.3f)\n",
                shape.name.c_str(), noisy.estimated_median, noisy.estimated_p90,
                noisy.estimated_worst);
  }
}

// Why the estimate exists: 3/7 overstates a solid's depth weight, so the paper network's
// algebraic rule admits more than the stated pixels (sqrt of the ratio).
TEST(DepthWeight, TheConstantOverstatesAnIsotropicCloud) {
  const Ratios cloud = Measure(Shapes().front(), 0.0, 17);
  EXPECT_GT(cloud.constant_median, 1.2);
  EXPECT_LT(cloud.constant_median, 1.6);
}

// A set whose projection keeps its spread (flat, facing the camera, far away) is where 3/7
// holds; the estimate agrees there.
TEST(DepthWeight, AFlatFrontoParallelSetGivesThreeSevenths) {
  geometry::NormalizedCorrespondences data;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> unit(-1, 1);
  for (int i = 0; i < 30; ++i) {
    const Eigen::Vector2d p(unit(rng), unit(rng));
    data.image.push_back(p * std::sqrt(2.0 / 3.0));  // x' = sqrt(2/3) [I 0] X'
    data.object.emplace_back(p.x(), p.y(), 1e-3 * unit(rng));
  }
  EXPECT_NEAR(neuropnp::EstimateDepthWeightSq(data), 3.0 / 7.0, 1e-3);
}

// The paper network keeps 3/7, so its figures reproduce; v2 (and any network told so) converts
// with the problem's own depth weight when it verifies algebraically.
TEST(DepthWeight, NetworksConvertTheThresholdAsConfigured) {
  const eval::PnPInstance instance = test_support::SatelliteInstance(0.3, 1.0, 5, 3.0);
  const absl::StatusOr<neuropnp::NeuroPnPNetwork> paper =
      neuropnp::BuildNetwork(instance.problem, neuropnp::NeuroPnPOptions());
  ASSERT_TRUE(paper.ok()) << paper.status();
  const double pixels = 3.0 / paper->data.pixels_per_unit;
  EXPECT_DOUBLE_EQ(paper->algebraic_threshold_sq,
                   neuropnp::kTypicalDepthWeightSq * pixels * pixels);
  neuropnp::NeuroPnPOptions v2 = neuropnp::V2Options();
  v2.verification = neuropnp::Verification::kAlgebraic;
  const absl::StatusOr<neuropnp::NeuroPnPNetwork> estimated =
      neuropnp::BuildNetwork(instance.problem, v2);
  ASSERT_TRUE(estimated.ok()) << estimated.status();
  EXPECT_DOUBLE_EQ(estimated->algebraic_threshold_sq,
                   neuropnp::EstimateDepthWeightSq(estimated->data) * pixels * pixels);
  EXPECT_LT(estimated->algebraic_threshold_sq, 0.9 * paper->algebraic_threshold_sq);
}

// A problem's preconditioned data under its true pose, and that pose's mean w^2.
struct Preconditioned {
  geometry::NormalizedCorrespondences data;
  double truth = 0;
};
Preconditioned CleanCloud(int n, uint64_t seed) {
  const geometry::CameraIntrinsics camera = ViewingCamera();
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Vector3d> points = Shapes().front().points;
  points.resize(static_cast<size_t>(n));
  const geometry::Pose pose = eval::RandomViewingPose(camera, 640, 480, Radius(points), rng);
  geometry::PnPProblem problem;
  problem.camera = camera;
  problem.points3d = points;
  problem.points2d = geometry::ProjectToPixels(camera, pose, points);
  Preconditioned out;
  out.data = *geometry::NormalizeCorrespondences(problem);
  out.truth = TrueDepthWeightSq(out.data, pose);
  return out;
}

// One outlier of any size among few points, or outliers in nearly half of them, do not move the
// estimate: its start is a least-median fit, not least squares.
TEST(DepthWeight, GrossAndManyOutliersDoNotSteerTheEstimate) {
  for (const double size : {10.0, 1e3, 1e6}) {
    Preconditioned p = CleanCloud(8, 21);
    p.data.image[3] += Eigen::Vector2d(size, -size);
    EXPECT_NEAR(neuropnp::EstimateDepthWeightSq(p.data) / p.truth, 1.0, 0.1) << size;
  }
  Preconditioned p = CleanCloud(20, 23);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> anywhere(-1.5, 1.5);
  for (int i = 0; i < 9; ++i)
    p.data.image[static_cast<size_t>(2 * i)] = {anywhere(rng), anywhere(rng)};
  EXPECT_NEAR(neuropnp::EstimateDepthWeightSq(p.data) / p.truth, 1.0, 0.1);
}

TEST(DepthWeight, DegenerateDataFallsBackToTheConstant) {
  geometry::NormalizedCorrespondences data;
  for (int i = 0; i < 3; ++i) {
    data.image.emplace_back(i, 0);
    data.object.emplace_back(i, 0, 0);
  }
  EXPECT_EQ(neuropnp::EstimateDepthWeightSq(data), neuropnp::kTypicalDepthWeightSq);
  // Collinear object points: no 3-point sample spans 3D, whatever their number.
  for (int i = 3; i < 12; ++i) {
    data.image.emplace_back(i, 0);
    data.object.emplace_back(i, 0, 0);
  }
  EXPECT_EQ(neuropnp::EstimateDepthWeightSq(data), neuropnp::kTypicalDepthWeightSq);
  // Not finite: the constant, not NaN.
  Preconditioned p = CleanCloud(10, 3);
  for (Eigen::Vector2d& x : p.data.image) x.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(neuropnp::EstimateDepthWeightSq(p.data), neuropnp::kTypicalDepthWeightSq);
}

}  // namespace
}  // namespace neuropose
