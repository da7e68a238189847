#include "objects/symmetry.h"

#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "geometry/metrics.h"
#include "geometry/se3.h"
#include "objects/object_catalog.h"

namespace neuropose::objects {
namespace {

// A unit vector perpendicular to `axis`.
Eigen::Vector3d Perpendicular(const Eigen::Vector3d& axis) {
  const Eigen::Vector3d trial =
      std::abs(axis.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return (trial - axis.dot(trial) * axis).normalized();
}

Eigen::Vector3d Apply(const geometry::Pose& motion, const Eigen::Vector3d& X) {
  return motion.R * X + motion.t;
}

}  // namespace

const char* SymmetryKindName(ObjectSymmetry::Kind kind) {
  switch (kind) {
    case ObjectSymmetry::Kind::kDiscrete:
      return "discrete";
    case ObjectSymmetry::Kind::kContinuous:
      return "continuous";
    case ObjectSymmetry::Kind::kNone:
      break;
  }
  return "none";
}

geometry::Pose TurnAboutAxis(const ObjectSymmetry& symmetry, double angle_rad) {
  geometry::Pose turn;
  turn.R = Eigen::AngleAxisd(angle_rad, symmetry.axis.normalized()).toRotationMatrix();
  turn.t = symmetry.centre - turn.R * symmetry.centre;
  return turn;
}

std::vector<geometry::Pose> ObjectSymmetry::Transforms() const {
  std::vector<geometry::Pose> transforms = {geometry::Pose{}};
  if (kind != Kind::kDiscrete) return transforms;
  for (int k = 1; k < order; ++k) transforms.push_back(TurnAboutAxis(*this, 2 * M_PI * k / order));
  return transforms;
}

double MaxSymmetryDeviation(const TriangleMesh& mesh, const geometry::Pose& motion) {
  double worst = 0;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d moved = Apply(motion, v);
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& w : mesh.vertices) {
      nearest = std::min(nearest, (moved - w).squaredNorm());
      if (nearest <= worst) break;  // this vertex cannot raise the maximum
    }
    worst = std::max(worst, nearest);
  }
  return std::sqrt(worst);
}

geometry::Pose ClosestSymmetricTruth(const ObjectSymmetry& symmetry, const geometry::Pose& estimate,
                                     const geometry::Pose& truth) {
  if (symmetry.kind == ObjectSymmetry::Kind::kContinuous) {
    // The turn θ about a maximizing trace(Rot(a, θ)ᵀ M), M = R_truthᵀ R_est:
    // trace = cos θ (tr M − aᵀMa) + sin θ a·w + aᵀMa, w the axial vector of M − Mᵀ.
    const Eigen::Matrix3d M = truth.R.transpose() * estimate.R;
    const Eigen::Vector3d a = symmetry.axis.normalized();
    const Eigen::Vector3d w(M(2, 1) - M(1, 2), M(0, 2) - M(2, 0), M(1, 0) - M(0, 1));
    const double theta = std::atan2(a.dot(w), M.trace() - a.dot(M * a));
    return geometry::Compose(truth, TurnAboutAxis(symmetry, theta));
  }
  geometry::Pose best = truth;
  double best_error = std::numeric_limits<double>::infinity();
  for (const geometry::Pose& g : symmetry.Transforms()) {
    const geometry::Pose copy = geometry::Compose(truth, g);
    const double error = geometry::RotationErrorDeg(copy.R, estimate.R);
    if (error < best_error) best_error = error, best = copy;
  }
  return best;
}

int CanonicalSymmetry(const ObjectSymmetry& symmetry, const Eigen::Matrix3d& R_object_to_camera) {
  if (symmetry.kind != ObjectSymmetry::Kind::kDiscrete) return 0;
  const Eigen::Vector3d d = Perpendicular(symmetry.axis.normalized());
  const std::vector<geometry::Pose> transforms = symmetry.Transforms();
  // Towards the camera is -z. A turn of the image about the optical axis (the training's
  // in-plane rotation) leaves z alone, so an augmented view keeps its canonical copy.
  int best = 0;
  double best_z = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < transforms.size(); ++k) {
    const double z = (R_object_to_camera * transforms[k].R * d).z();
    if (z < best_z - 1e-12) best_z = z, best = static_cast<int>(k);
  }
  return best;
}

std::vector<int> LandmarkPermutation(const std::vector<Eigen::Vector3d>& landmarks,
                                     const geometry::Pose& motion, double tolerance) {
  std::vector<int> permutation(landmarks.size(), -1);
  std::vector<bool> taken(landmarks.size(), false);
  for (size_t i = 0; i < landmarks.size(); ++i) {
    const Eigen::Vector3d moved = Apply(motion, landmarks[i]);
    for (size_t j = 0; j < landmarks.size(); ++j) {
      if (!taken[j] && (moved - landmarks[j]).norm() <= tolerance) {
        permutation[i] = static_cast<int>(j);
        taken[j] = true;
        break;
      }
    }
    if (permutation[i] < 0) return {};
  }
  return permutation;
}

CanonicalLabels::CanonicalLabels(const ObjectSymmetry& symmetry,
                                 const std::vector<Eigen::Vector3d>& landmarks)
    : symmetry_(symmetry) {
  if (symmetry.kind != ObjectSymmetry::Kind::kDiscrete) return;
  // The catalog computes the copies exactly: only rounding separates a copy from its landmark.
  double scale = 0;
  for (const Eigen::Vector3d& X : landmarks) scale = std::max(scale, X.norm());
  for (const geometry::Pose& g : symmetry.Transforms()) {
    permutations_.push_back(LandmarkPermutation(landmarks, g, 1e-9 * std::max(scale, 1.0)));
    if (permutations_.back().empty()) {
      permutations_.clear();
      return;
    }
  }
}

std::vector<Eigen::Vector2d> CanonicalLabels::Of(
    const Eigen::Matrix3d& R_object_to_camera,
    const std::vector<Eigen::Vector2d>& truth_points) const {
  if (!active()) return truth_points;
  const std::vector<int>& permutation =
      permutations_[CanonicalSymmetry(symmetry_, R_object_to_camera)];
  std::vector<Eigen::Vector2d> labels(truth_points.size());
  for (size_t i = 0; i < labels.size(); ++i) labels[i] = truth_points[permutation[i]];
  return labels;
}

std::vector<Eigen::Vector3d> SymmetricFarthestPointLandmarks(const TriangleMesh& mesh, int count,
                                                             const ObjectSymmetry& symmetry) {
  if (symmetry.kind != ObjectSymmetry::Kind::kDiscrete) return FarthestPointLandmarks(mesh, count);
  const std::vector<Eigen::Vector3d>& v = mesh.vertices;
  std::vector<Eigen::Vector3d> chosen;
  if (v.empty() || count <= 0) return chosen;
  const std::vector<geometry::Pose> transforms = symmetry.Transforms();
  const auto [low, high] = Bounds(mesh);
  const double same = 1e-6 * (high - low).norm();  // copies closer than this are one point
  size_t next = FarthestVertexFrom(mesh, VertexCentroid(mesh));
  std::vector<double> distance(v.size(), std::numeric_limits<double>::infinity());
  while (true) {
    std::vector<Eigen::Vector3d> orbit;
    for (const geometry::Pose& g : transforms) {
      const Eigen::Vector3d copy = Apply(g, v[next]);
      bool known = false;
      for (const Eigen::Vector3d& o : orbit) known = known || (o - copy).norm() <= same;
      if (!known) orbit.push_back(copy);
    }
    if (chosen.size() + orbit.size() > static_cast<size_t>(count)) break;
    for (const Eigen::Vector3d& o : orbit) {
      chosen.push_back(o);
      for (size_t i = 0; i < v.size(); ++i) {
        distance[i] = std::min(distance[i], (v[i] - o).squaredNorm());
      }
    }
    // A vertex next to the axis would bring a copy next to itself: two landmarks no view tells
    // apart by position. Its own copies count among the points it must be far from.
    auto score = [&](size_t i) {
      double d = distance[i];
      for (size_t k = 1; k < transforms.size(); ++k) {
        const double self = (Apply(transforms[k], v[i]) - v[i]).squaredNorm();
        if (self > same * same) d = std::min(d, self);
      }
      return d;
    };
    next = 0;
    double best = score(0);
    for (size_t i = 1; i < v.size(); ++i) {
      if (const double d = score(i); d > best) best = d, next = i;
    }
    if (best <= same * same) break;  // every vertex is covered
  }
  return chosen;
}

}  // namespace neuropose::objects
