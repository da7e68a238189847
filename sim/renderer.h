// A small software rasterizer for event simulation: a triangle mesh under a pose, seen by a
// pinhole camera with optional OpenCV lens distortion, flat-shaded by one directional light
// plus ambient light, over a uniform background.
//
// Pixel convention (OpenCV's): pixel (x, y) is centred on the continuous image point (x, y)
// and covers [x - ½, x + ½) × [y - ½, y + ½). Each pixel is the mean of supersample² samples on
// a regular grid inside it, so edges are anti-aliased and a sub-pixel motion changes the
// intensity smoothly (what a contrast-threshold event model needs).
//
// Distortion: the mesh is rasterized on an undistorted (ideal pinhole) canvas covering every
// ray the sensor sees, then resampled bilinearly through the distortion model
// (cv::undistortPoints for every sensor pixel, once, at Create). Triangles with a vertex
// closer than `near_plane` to the camera are left out (no clipping); both faces are lit.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "objects/camera.h"
#include "objects/triangle_mesh.h"
#include "sim/scene.h"

namespace neuropose::sim {

struct ShadingOptions {
  double albedo = 0.8;   // the object's reflectance, [0, 1]
  double ambient = 0.2;  // light reaching every face, as a fraction of the direct light
  // Camera frame, pointing from the scene towards the light (normalized at Create).
  Eigen::Vector3d light_direction = Eigen::Vector3d(-0.4, -0.5, -1.0);
  double background = 0.1;   // intensity where the object is not, [0, 1]
  int supersample = 2;       // samples per pixel along each axis, 1..8
  double near_plane = 1e-3;  // in the mesh's unit
  // A landmark is hidden when the surface in front of it is nearer by more than this
  // fraction of its depth.
  double occlusion_tolerance = 0.01;
};

class Renderer {
 public:
  // INVALID_ARGUMENT for options outside their ranges.
  static absl::StatusOr<Renderer> Create(const objects::Camera& camera,
                                         const objects::TriangleMesh& mesh,
                                         const ShadingOptions& shading);

  // Renders the mesh under `pose` (object to camera): intensity is resized to height × width,
  // row-major, values in [0, 1]. Keeps the depth for Visible().
  void Render(const geometry::Pose& pose, std::vector<float>& intensity);

  // For the pose of the last Render(): whether each object point is in front of the camera,
  // projects inside the sensor, and is not hidden behind the rendered surface. `pixels` are the
  // points' projections under that pose (geometry::ProjectToPixels), which callers already have.
  std::vector<uint8_t> Visible(const geometry::Pose& pose,
                               const std::vector<Eigen::Vector3d>& points,
                               const std::vector<Eigen::Vector2d>& pixels) const;

  // Triangles rasterized by the last Render() (in front of the near plane and not degenerate).
  int64_t triangles_drawn() const { return triangles_drawn_; }

 private:
  Renderer() = default;
  void Rasterize(const geometry::Pose& pose);
  // Sample-grid position of an ideal pinhole pixel coordinate.
  double SampleU(double u) const { return (u - canvas_u0_ + 0.5) * ss_ - 0.5; }
  double SampleV(double v) const { return (v - canvas_v0_ + 0.5) * ss_ - 0.5; }

  objects::Camera camera_;
  objects::TriangleMesh mesh_;
  ShadingOptions shading_;
  Eigen::Vector3d light_;
  int ss_ = 1;
  // The ideal canvas: pixel (0, 0) is ideal pixel (canvas_u0_, canvas_v0_); canvas_w_ ×
  // canvas_h_ pixels, each ss_ × ss_ samples.
  int canvas_u0_ = 0;
  int canvas_v0_ = 0;
  int canvas_w_ = 0;
  int canvas_h_ = 0;
  bool distorted_ = false;
  cv::Mat map_x_, map_y_;  // sensor pixel -> canvas pixel (distorted cameras only)

  std::vector<float> samples_;    // shaded samples, (canvas_h_·ss_) × (canvas_w_·ss_)
  std::vector<float> inv_depth_;  // 1/z per sample, 0 where no surface
  std::vector<Eigen::Vector3d> camera_vertices_;
  int64_t triangles_drawn_ = 0;
};

}  // namespace neuropose::sim
