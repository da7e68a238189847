// What an object cannot show: the rigid motions of its own frame that leave its shape unchanged.
// A symmetric object's landmarks are chosen closed under its symmetries, training labels it in
// one canonical pose per view, and the evaluation reports the error up to a symmetry (the
// minimum over the symmetric copies of the truth, as BOP's MSSD does) beside the plain one.
//
// Everything here is about shape only: the simulator renders geometry, not texture, so a
// bottle whose label would tell its front from its back is still symmetric to our events.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/types.h"
#include "objects/triangle_mesh.h"

namespace neuropose::objects {

struct ObjectSymmetry {
  enum class Kind { kNone, kDiscrete, kContinuous };
  Kind kind = Kind::kNone;
  // kDiscrete: the turns by k · 360° / order (k = 0 .. order - 1) about `axis` through `centre`;
  // kContinuous: every turn about it. Object frame, the mesh's unit; axis of unit length.
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  int order = 1;
  // How it was found (the mesh's measured deviation under the turn) or why it is stated.
  std::string reason;

  // The discrete symmetries as object-frame motions X -> R X + t, the identity first; for
  // kNone only the identity, for kContinuous the identity only (use ClosestSymmetricTruth).
  std::vector<geometry::Pose> Transforms() const;
};

// "none", "discrete" or "continuous".
const char* SymmetryKindName(ObjectSymmetry::Kind kind);

// The turn by `angle_rad` about the symmetry's axis through its centre, as a motion of the
// object frame.
geometry::Pose TurnAboutAxis(const ObjectSymmetry& symmetry, double angle_rad);

// The largest distance from a moved vertex to the nearest vertex of the unmoved mesh: zero
// for an exact symmetry of the vertex set, about the vertex spacing for one of the surface.
double MaxSymmetryDeviation(const TriangleMesh& mesh, const geometry::Pose& motion);

// The copy of `truth` (object to camera) nearest to `estimate` in rotation over the object's
// symmetries: truth ∘ g for the g that minimizes the rotation error (for kContinuous, the exact
// minimizer over all turns). For kNone, `truth` itself.
geometry::Pose ClosestSymmetricTruth(const ObjectSymmetry& symmetry, const geometry::Pose& estimate,
                                     const geometry::Pose& truth);

// The index into Transforms() of the copy that training labels a view with: the one that turns
// a fixed direction perpendicular to the axis most towards the camera (camera -z). It depends
// on the view only (every symmetric copy of a pose gets the same copy), so a network is never
// asked to tell apart poses that look the same, and not on a turn about the optical axis, so
// in-plane augmentation keeps it. 0 for kNone and kContinuous.
int CanonicalSymmetry(const ObjectSymmetry& symmetry, const Eigen::Matrix3d& R_object_to_camera);

// perm[i] = j where motion(landmarks[i]) is landmarks[j] within `tolerance`; empty when the set
// is not closed under the motion.
std::vector<int> LandmarkPermutation(const std::vector<Eigen::Vector3d>& landmarks,
                                     const geometry::Pose& motion, double tolerance);

// How a symmetric object's views are labelled: the landmarks of the view's canonical copy
// (CanonicalSymmetry), so that symmetric copies of a pose, which look the same, get the same
// labels. Identity for an asymmetric object or a landmark set not closed under the symmetry.
class CanonicalLabels {
 public:
  CanonicalLabels(const ObjectSymmetry& symmetry, const std::vector<Eigen::Vector3d>& landmarks);

  // Whether the labels differ from the truth's for some view.
  bool active() const { return !permutations_.empty(); }

  // `truth_points[i]` is landmark i's projection under a pose with rotation `R_object_to_camera`;
  // the result's i-th entry is landmark i's of the canonical copy.
  std::vector<Eigen::Vector2d> Of(const Eigen::Matrix3d& R_object_to_camera,
                                  const std::vector<Eigen::Vector2d>& truth_points) const;

 private:
  ObjectSymmetry symmetry_;
  std::vector<std::vector<int>> permutations_;  // per Transforms() entry
};

// Farthest-point landmarks (FarthestPointLandmarks' rule) made closed under a discrete symmetry:
// each vertex chosen brings its symmetric copies, and the next one is the vertex farthest from
// every landmark so far and from its own copies (so no two landmarks of a pair sit side by side
// near the axis). For kNone, FarthestPointLandmarks itself. At most `count` points; fewer when
// the next vertex's copies would not fit.
std::vector<Eigen::Vector3d> SymmetricFarthestPointLandmarks(const TriangleMesh& mesh, int count,
                                                             const ObjectSymmetry& symmetry);

}  // namespace neuropose::objects
