// Object symmetries (objects/symmetry.h) and operating envelopes (sim/object_catalog.h): the
// declared symmetries hold on the meshes and others do not, symmetric copies of a view get the
// same labels, the error up to a symmetry is the minimum over the copies, and each envelope
// draws the poses it says. The real meshes are checked when ../shared/data is present.
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "geometry/metrics.h"
#include "geometry/se3.h"
#include "objects/object_catalog.h"
#include "objects/symmetry.h"
#include "sim/object_catalog.h"
#include "sim/random_trajectory.h"
#include "tests/shared_data.h"

namespace neuropose::objects {
namespace {

double Diameter(const TriangleMesh& mesh) {
  const auto [low, high] = Bounds(mesh);
  return (high - low).norm();
}

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng))
      .normalized()
      .toRotationMatrix();
}

// A box 4 x 2 x 1 centred at (1, 2, 3): two-fold symmetric about the z axis through its centre.
TriangleMesh Box() {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back(1 + ((i & 1) ? 2 : -2), 2 + ((i & 2) ? 1 : -1),
                               3 + ((i & 4) ? 0.5 : -0.5));
  }
  mesh.triangles = {{0, 1, 2}, {1, 3, 2}, {4, 5, 6}, {5, 7, 6}};
  return mesh;
}

ObjectSymmetry BoxSymmetry() {
  ObjectSymmetry symmetry;
  symmetry.kind = ObjectSymmetry::Kind::kDiscrete;
  symmetry.order = 2;
  symmetry.centre = Eigen::Vector3d(1, 2, 3);
  return symmetry;
}

TEST(ObjectSymmetry, TheMustardBottleIsTwoFoldSymmetricAboutItsLongAxisOnly) {
  const std::string path = test_support::SharedDataPath("meshes/mustard_bottle.obj");
  if (path.empty()) GTEST_SKIP() << "../shared/data/meshes/mustard_bottle.obj not present";
  absl::StatusOr<ReferenceObject> mustard = LoadReferenceObject("mustard", path);
  ASSERT_TRUE(mustard.ok()) << mustard.status();
  const ObjectSymmetry& symmetry = mustard->symmetry;
  ASSERT_EQ(symmetry.kind, ObjectSymmetry::Kind::kDiscrete);
  ASSERT_EQ(symmetry.order, 2);
  const double diameter = Diameter(mustard->mesh);
  const std::vector<geometry::Pose> transforms = symmetry.Transforms();
  ASSERT_EQ(transforms.size(), 2u);
  EXPECT_LT(MaxSymmetryDeviation(mustard->mesh, transforms[1]), 0.03 * diameter);
  // Not continuous: a quarter turn about the same axis moves the oval body.
  EXPECT_GT(MaxSymmetryDeviation(mustard->mesh, TurnAboutAxis(symmetry, M_PI / 2)),
            0.08 * diameter);
  // Nor symmetric end over end: the cap is not the base.
  ObjectSymmetry across = symmetry;
  across.axis = Eigen::Vector3d::UnitX();
  across.centre.z() = 0.09;
  EXPECT_GT(MaxSymmetryDeviation(mustard->mesh, TurnAboutAxis(across, M_PI)), 0.08 * diameter);
  // Its landmarks are closed under the turn, and no landmark is its own copy.
  const std::vector<int> permutation = LandmarkPermutation(mustard->landmarks, transforms[1], 1e-9);
  ASSERT_EQ(permutation.size(), 24u);
  for (size_t i = 0; i < permutation.size(); ++i) EXPECT_NE(permutation[i], static_cast<int>(i));
}

TEST(ObjectSymmetry, FreshHasNoHalfTurnSymmetry) {
  const std::string path = test_support::SharedDataPath("fresh/satty-4-far.json");
  if (path.empty()) GTEST_SKIP() << "../shared/data/fresh/satty-4-far.json not present";
  absl::StatusOr<ReferenceObject> fresh = LoadReferenceObject("fresh", path);
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  EXPECT_EQ(fresh->symmetry.kind, ObjectSymmetry::Kind::kNone);
  // Half turns about each principal axis through the centroid move it by over 10% of its size.
  ObjectSymmetry trial;
  for (const Eigen::Vector3d& v : fresh->mesh.vertices) trial.centre += v;
  trial.centre /= static_cast<double>(fresh->mesh.vertices.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& v : fresh->mesh.vertices) {
    scatter += (v - trial.centre) * (v - trial.centre).transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(scatter);
  const double diameter = Diameter(fresh->mesh);
  for (int k = 0; k < 3; ++k) {
    trial.axis = axes.eigenvectors().col(k);
    EXPECT_GT(MaxSymmetryDeviation(fresh->mesh, TurnAboutAxis(trial, M_PI)), 0.1 * diameter) << k;
  }
}

TEST(ObjectSymmetry, SymmetricLandmarksAreClosedAndAsymmetricOnesAreFarthestPoint) {
  const TriangleMesh box = Box();
  const ObjectSymmetry symmetry = BoxSymmetry();
  const std::vector<Eigen::Vector3d> landmarks = SymmetricFarthestPointLandmarks(box, 5, symmetry);
  // Pairs of corners: 4 of 5 fit.
  ASSERT_EQ(landmarks.size(), 4u);
  EXPECT_EQ(LandmarkPermutation(landmarks, symmetry.Transforms()[1], 1e-9).size(), 4u);
  EXPECT_EQ(SymmetricFarthestPointLandmarks(box, 8, symmetry).size(), 8u);
  const ObjectSymmetry none;
  const std::vector<Eigen::Vector3d> plain = SymmetricFarthestPointLandmarks(box, 3, none);
  const std::vector<Eigen::Vector3d> farthest = FarthestPointLandmarks(box, 3);
  ASSERT_EQ(plain.size(), farthest.size());
  for (size_t i = 0; i < plain.size(); ++i) EXPECT_EQ(plain[i], farthest[i]);
  EXPECT_TRUE(LandmarkPermutation(farthest, symmetry.Transforms()[1], 1e-9).empty())
      << "three corners cannot be closed under the turn";
}

TEST(ObjectSymmetry, SymmetricCopiesOfAViewGetTheSameLabels) {
  const TriangleMesh box = Box();
  const ObjectSymmetry symmetry = BoxSymmetry();
  const std::vector<Eigen::Vector3d> landmarks = SymmetricFarthestPointLandmarks(box, 8, symmetry);
  const CanonicalLabels labels(symmetry, landmarks);
  ASSERT_TRUE(labels.active());
  const geometry::Pose turn = symmetry.Transforms()[1];
  std::mt19937_64 rng(3);
  int relabelled = 0;
  for (int trial = 0; trial < 200; ++trial) {
    geometry::Pose pose{RandomRotation(rng), Eigen::Vector3d(0.1, -0.2, 20)};
    const geometry::Pose copy = geometry::Compose(pose, turn);
    // A pinhole view of the landmarks under a pose (the labels only permute, so any projection
    // will do).
    auto project = [&](const geometry::Pose& p) {
      std::vector<Eigen::Vector2d> points;
      for (const Eigen::Vector3d& X : landmarks) {
        const Eigen::Vector3d c = p.R * X + p.t;
        points.emplace_back(500 * c.x() / c.z(), 500 * c.y() / c.z());
      }
      return points;
    };
    const std::vector<Eigen::Vector2d> a = labels.Of(pose.R, project(pose));
    const std::vector<Eigen::Vector2d> b = labels.Of(copy.R, project(copy));
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i)
      EXPECT_LT((a[i] - b[i]).norm(), 1e-9) << trial << " " << i;
    relabelled += (a[0] - project(pose)[0]).norm() > 1e-9;
    // A turn of the camera about its optical axis (the training's in-plane augmentation) keeps
    // the canonical copy.
    const Eigen::Matrix3d roll =
        Eigen::AngleAxisd(0.4 * (trial % 5 - 2), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    EXPECT_EQ(CanonicalSymmetry(symmetry, roll * pose.R), CanonicalSymmetry(symmetry, pose.R));
  }
  // About half the views are labelled by their turned copy.
  EXPECT_GT(relabelled, 60);
  EXPECT_LT(relabelled, 140);
  EXPECT_FALSE(CanonicalLabels(ObjectSymmetry{}, landmarks).active());
}

TEST(ObjectSymmetry, ErrorUpToSymmetryIsTheMinimumOverTheCopies) {
  std::mt19937_64 rng(11);
  const ObjectSymmetry discrete = BoxSymmetry();
  ObjectSymmetry continuous = discrete;
  continuous.kind = ObjectSymmetry::Kind::kContinuous;
  continuous.axis = Eigen::Vector3d(1, 2, 2).normalized();
  for (int trial = 0; trial < 50; ++trial) {
    const geometry::Pose truth{RandomRotation(rng), Eigen::Vector3d(0, 0, 10)};
    // An estimate near the turned copy: the plain error is near 180°, up to symmetry small.
    geometry::Pose estimate = geometry::Compose(truth, discrete.Transforms()[1]);
    estimate.R = estimate.R * geometry::So3Exp(Eigen::Vector3d(0.01, -0.02, 0.015));
    const geometry::Pose closest = ClosestSymmetricTruth(discrete, estimate, truth);
    EXPECT_LT(geometry::RotationErrorDeg(closest.R, estimate.R), 2.0);
    EXPECT_GT(geometry::RotationErrorDeg(truth.R, estimate.R), 170.0);
    EXPECT_LT((closest.t - estimate.t).norm(), 1e-9) << "the copy's translation comes along";
    // Continuous: the closed form against a fine search over the turn.
    const geometry::Pose other{RandomRotation(rng), truth.t};
    const geometry::Pose exact = ClosestSymmetricTruth(continuous, other, truth);
    double searched = 360;
    for (int k = 0; k < 36000; ++k) {
      const geometry::Pose copy =
          geometry::Compose(truth, TurnAboutAxis(continuous, 2 * M_PI * k / 36000));
      searched = std::min(searched, geometry::RotationErrorDeg(copy.R, other.R));
    }
    const double found = geometry::RotationErrorDeg(exact.R, other.R);
    EXPECT_LE(found, searched + 1e-9);
    EXPECT_GT(found, searched - 0.02);
  }
  const ObjectSymmetry none;
  const geometry::Pose truth{RandomRotation(rng), Eigen::Vector3d(1, 2, 3)};
  const geometry::Pose estimate{RandomRotation(rng), Eigen::Vector3d(1, 2, 4)};
  EXPECT_EQ(ClosestSymmetricTruth(none, estimate, truth).R, truth.R);
}

TEST(OperatingEnvelope, EachObjectNamesItsEnvelopesAndRefusesOthers) {
  EXPECT_EQ(sim::EnvelopeNames("builtin"), std::vector<std::string>{"any-attitude"});
  EXPECT_EQ(sim::EnvelopeNames("mustard"),
            (std::vector<std::string>{"epose-like", "any-attitude"}));
  EXPECT_EQ(sim::EnvelopeNames("fresh"),
            (std::vector<std::string>{"fresh-annotated", "any-attitude"}));
  absl::StatusOr<sim::SimObject> builtin = sim::LoadSimObject("builtin", "", "upright");
  ASSERT_FALSE(builtin.ok());
  EXPECT_EQ(builtin.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(builtin.status().message().find("any-attitude"), std::string::npos);
  absl::StatusOr<sim::SimObject> loaded = sim::LoadSimObject("builtin");
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->envelope.name, "any-attitude");
  const nlohmann::json json = sim::EnvelopeToJson(loaded->envelope);
  EXPECT_EQ(json["attitudes"], "uniform");
  EXPECT_EQ(json["depth"][0], 4.5);
  EXPECT_FALSE(json["source"].get<std::string>().empty());
}

TEST(OperatingEnvelope, UprightAttitudesStayWithinTheirTiltAndTurnThroughEveryYaw) {
  objects::Camera camera;
  camera.width = 346;
  camera.height = 260;
  camera.intrinsics.K << 292.52, 0, 172.61, 0, 293.19, 130.125, 0, 0, 1;
  sim::RandomMotionOptions motion;
  motion.upright_axis = Eigen::Vector3d::UnitZ();
  motion.max_tilt_deg = 25;
  motion.min_depth = 0.38;
  motion.max_depth = 0.55;
  motion.min_angular_rate = 0.35;
  motion.max_angular_rate = 0.70;
  std::mt19937_64 rng(5);
  double max_tilt = 0, min_rate = 1e9, max_rate = 0;
  std::vector<int> yaw_bins(8, 0);
  for (int trial = 0; trial < 400; ++trial) {
    const sim::PoseTrajectory trajectory = sim::RandomTrajectory(camera, motion, rng);
    const geometry::Pose start = trajectory.At(trajectory.start_us());
    const geometry::Pose end = trajectory.At(trajectory.end_us());
    const Eigen::Vector3d up = start.R * Eigen::Vector3d::UnitZ();
    max_tilt = std::max(max_tilt, std::acos(std::clamp(-up.y(), -1.0, 1.0)) * 180 / M_PI);
    // Yaw: where the object's x axis points, seen along the (nearly vertical) up axis.
    const Eigen::Vector3d x = start.R * Eigen::Vector3d::UnitX();
    const double yaw = std::atan2(x.z(), x.x()) + M_PI;
    ++yaw_bins[std::min(7, static_cast<int>(yaw / (2 * M_PI) * 8))];
    const double seconds = static_cast<double>(motion.duration_us) * 1e-6;
    const double rate = geometry::RotationErrorDeg(start.R, end.R) * M_PI / 180 / seconds;
    min_rate = std::min(min_rate, rate);
    max_rate = std::max(max_rate, rate);
    EXPECT_GE(start.t.z(), 0.38 - 1e-12);
    EXPECT_LE(start.t.z(), 0.55 + 1e-12);
  }
  EXPECT_LE(max_tilt, 25 + 1e-9);
  EXPECT_GT(max_tilt, 20) << "the tilt range is used";
  for (int count : yaw_bins) EXPECT_GT(count, 25) << "every yaw is drawn";
  EXPECT_GE(min_rate, 0.35 - 1e-9);
  EXPECT_LE(max_rate, 0.70 + 1e-9);
}

}  // namespace
}  // namespace neuropose::objects
