#include "sim/renderer.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace neuropose::sim {
namespace {

// The canvas may extend this far past the sensor on each side (in sensor sizes): strong
// barrel distortion maps the corners far out, and rays beyond are not worth rendering.
constexpr double kMaxCanvasOverhang = 1.0;

bool InUnit(double x) { return x >= 0 && x <= 1; }

}  // namespace

absl::StatusOr<Renderer> Renderer::Create(const objects::Camera& camera,
                                          const objects::TriangleMesh& mesh,
                                          const ShadingOptions& shading) {
  if (!InUnit(shading.albedo) || !InUnit(shading.ambient) || !InUnit(shading.background)) {
    return absl::InvalidArgumentError("albedo, ambient and background must lie in [0, 1]");
  }
  if (shading.supersample < 1 || shading.supersample > 8) {
    return absl::InvalidArgumentError("supersample must be in 1..8");
  }
  if (!(shading.near_plane > 0) || !(shading.occlusion_tolerance >= 0)) {
    return absl::InvalidArgumentError("near_plane must be > 0 and occlusion_tolerance >= 0");
  }
  if (!shading.light_direction.allFinite() || shading.light_direction.norm() == 0) {
    return absl::InvalidArgumentError("the light direction must be a non-zero vector");
  }
  if (camera.width < 1 || camera.height < 1 || camera.width > objects::kMaxSensorSide ||
      camera.height > objects::kMaxSensorSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("sensor sides must be in [1, ", objects::kMaxSensorSide, "]"));
  }
  Renderer r;
  r.camera_ = camera;
  r.mesh_ = mesh;
  r.shading_ = shading;
  r.light_ = shading.light_direction.normalized();
  r.ss_ = shading.supersample;
  r.distorted_ = !camera.intrinsics.distortion.empty();
  if (!r.distorted_) {
    r.canvas_w_ = camera.width;
    r.canvas_h_ = camera.height;
  } else {
    // Where each sensor pixel's ray meets the ideal image plane, in ideal pixels.
    std::vector<cv::Point2f> sensor;
    sensor.reserve(static_cast<size_t>(camera.width) * static_cast<size_t>(camera.height));
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) sensor.emplace_back(x, y);
    }
    cv::Mat K;
    cv::eigen2cv(camera.intrinsics.K, K);
    std::vector<cv::Point2f> ideal;
    cv::undistortPoints(
        sensor, ideal, K, camera.intrinsics.distortion, cv::noArray(), K,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-6));
    const double max_u = camera.width * (1 + kMaxCanvasOverhang);
    const double min_u = -camera.width * kMaxCanvasOverhang;
    const double max_v = camera.height * (1 + kMaxCanvasOverhang);
    const double min_v = -camera.height * kMaxCanvasOverhang;
    double lo_u = max_u, hi_u = min_u, lo_v = max_v, hi_v = min_v;
    for (const cv::Point2f& q : ideal) {
      if (!std::isfinite(q.x) || !std::isfinite(q.y)) continue;
      lo_u = std::min(lo_u, std::clamp<double>(q.x, min_u, max_u));
      hi_u = std::max(hi_u, std::clamp<double>(q.x, min_u, max_u));
      lo_v = std::min(lo_v, std::clamp<double>(q.y, min_v, max_v));
      hi_v = std::max(hi_v, std::clamp<double>(q.y, min_v, max_v));
    }
    if (lo_u > hi_u || lo_v > hi_v) {
      return absl::InvalidArgumentError("the distortion model maps no pixel to a finite ray");
    }
    r.canvas_u0_ = static_cast<int>(std::floor(lo_u)) - 1;
    r.canvas_v0_ = static_cast<int>(std::floor(lo_v)) - 1;
    r.canvas_w_ = static_cast<int>(std::ceil(hi_u)) + 2 - r.canvas_u0_;
    r.canvas_h_ = static_cast<int>(std::ceil(hi_v)) + 2 - r.canvas_v0_;
    r.map_x_.create(camera.height, camera.width, CV_32F);
    r.map_y_.create(camera.height, camera.width, CV_32F);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const cv::Point2f& q = ideal[static_cast<size_t>(y) * camera.width + x];
        const bool ok = std::isfinite(q.x) && std::isfinite(q.y);
        // Off the canvas (-1) reads the background (BORDER_CONSTANT).
        r.map_x_.at<float>(y, x) = ok ? q.x - static_cast<float>(r.canvas_u0_) : -1.f;
        r.map_y_.at<float>(y, x) = ok ? q.y - static_cast<float>(r.canvas_v0_) : -1.f;
      }
    }
  }
  const size_t samples = static_cast<size_t>(r.canvas_w_) * static_cast<size_t>(r.ss_) *
                         static_cast<size_t>(r.canvas_h_) * static_cast<size_t>(r.ss_);
  r.samples_.resize(samples);
  r.inv_depth_.resize(samples);
  return r;
}

void Renderer::Rasterize(const geometry::Pose& pose) {
  const float background = static_cast<float>(shading_.background);
  std::fill(samples_.begin(), samples_.end(), background);
  std::fill(inv_depth_.begin(), inv_depth_.end(), 0.f);
  triangles_drawn_ = 0;
  camera_vertices_.resize(mesh_.vertices.size());
  for (size_t i = 0; i < mesh_.vertices.size(); ++i) {
    camera_vertices_[i] = pose.R * mesh_.vertices[i] + pose.t;
  }
  const Eigen::Matrix3d& K = camera_.intrinsics.K;
  const int sw = canvas_w_ * ss_;
  const int sh = canvas_h_ * ss_;
  for (const std::array<int, 3>& tri : mesh_.triangles) {
    const Eigen::Vector3d& X0 = camera_vertices_[static_cast<size_t>(tri[0])];
    const Eigen::Vector3d& X1 = camera_vertices_[static_cast<size_t>(tri[1])];
    const Eigen::Vector3d& X2 = camera_vertices_[static_cast<size_t>(tri[2])];
    if (X0.z() < shading_.near_plane || X1.z() < shading_.near_plane ||
        X2.z() < shading_.near_plane) {
      continue;
    }
    Eigen::Vector3d normal = (X1 - X0).cross(X2 - X0);
    const double area3d = normal.norm();
    if (!(area3d > 0)) continue;
    normal /= area3d;
    if (normal.dot(X0) > 0) normal = -normal;  // the face the camera sees
    const double lit =
        shading_.ambient + (1 - shading_.ambient) * std::max(0.0, normal.dot(light_));
    const float shade = static_cast<float>(std::clamp(shading_.albedo * lit, 0.0, 1.0));

    double su[3], sv[3], iz[3];
    const Eigen::Vector3d* X[3] = {&X0, &X1, &X2};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d x = K * *X[k];
      iz[k] = 1.0 / X[k]->z();
      su[k] = SampleU(x.x() * iz[k]);
      sv[k] = SampleV(x.y() * iz[k]);
    }
    const double area = (su[1] - su[0]) * (sv[2] - sv[0]) - (su[2] - su[0]) * (sv[1] - sv[0]);
    if (std::abs(area) < 1e-12) continue;
    const int i0 = std::max(0, static_cast<int>(std::ceil(std::min({su[0], su[1], su[2]}))));
    const int i1 = std::min(sw - 1, static_cast<int>(std::floor(std::max({su[0], su[1], su[2]}))));
    const int j0 = std::max(0, static_cast<int>(std::ceil(std::min({sv[0], sv[1], sv[2]}))));
    const int j1 = std::min(sh - 1, static_cast<int>(std::floor(std::max({sv[0], sv[1], sv[2]}))));
    if (i0 > i1 || j0 > j1) continue;
    ++triangles_drawn_;
    const double inv_area = 1.0 / area;
    // Barycentric weights are affine in the sample position: step them per sample.
    const auto edge = [&](int a, int b, double u, double v) {
      return (su[b] - su[a]) * (v - sv[a]) - (sv[b] - sv[a]) * (u - su[a]);
    };
    const double du0 = -(sv[2] - sv[1]) * inv_area, du1 = -(sv[0] - sv[2]) * inv_area;
    for (int j = j0; j <= j1; ++j) {
      double w0 = edge(1, 2, i0, j) * inv_area;
      double w1 = edge(2, 0, i0, j) * inv_area;
      float* row = samples_.data() + static_cast<size_t>(j) * sw;
      float* depth_row = inv_depth_.data() + static_cast<size_t>(j) * sw;
      for (int i = i0; i <= i1; ++i, w0 += du0, w1 += du1) {
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const float inv_z = static_cast<float>(w0 * iz[0] + w1 * iz[1] + w2 * iz[2]);
        if (inv_z <= depth_row[i]) continue;
        depth_row[i] = inv_z;
        row[i] = shade;
      }
    }
  }
}

void Renderer::Render(const geometry::Pose& pose, std::vector<float>& intensity) {
  Rasterize(pose);
  const int sw = canvas_w_ * ss_;
  const float scale = 1.0f / static_cast<float>(ss_ * ss_);
  const auto canvas_pixel = [&](int cx, int cy) {
    float sum = 0;
    for (int dy = 0; dy < ss_; ++dy) {
      const float* row = samples_.data() + static_cast<size_t>(cy * ss_ + dy) * sw + cx * ss_;
      for (int dx = 0; dx < ss_; ++dx) sum += row[dx];
    }
    return sum * scale;
  };
  intensity.resize(static_cast<size_t>(camera_.width) * static_cast<size_t>(camera_.height));
  if (!distorted_) {
    for (int y = 0; y < camera_.height; ++y) {
      for (int x = 0; x < camera_.width; ++x) {
        intensity[static_cast<size_t>(y) * camera_.width + x] = canvas_pixel(x, y);
      }
    }
    return;
  }
  cv::Mat canvas(canvas_h_, canvas_w_, CV_32F);
  for (int y = 0; y < canvas_h_; ++y) {
    float* row = canvas.ptr<float>(y);
    for (int x = 0; x < canvas_w_; ++x) row[x] = canvas_pixel(x, y);
  }
  cv::Mat out(camera_.height, camera_.width, CV_32F, intensity.data());
  cv::remap(canvas, out, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(shading_.background));
}

std::vector<uint8_t> Renderer::Visible(const geometry::Pose& pose,
                                       const std::vector<Eigen::Vector3d>& points,
                                       const std::vector<Eigen::Vector2d>& pixels) const {
  std::vector<uint8_t> visible(points.size(), 0);
  const int sw = canvas_w_ * ss_;
  const int sh = canvas_h_ * ss_;
  for (size_t n = 0; n < points.size(); ++n) {
    const Eigen::Vector3d X = pose.R * points[n] + pose.t;
    if (!(X.z() > 0)) continue;
    const Eigen::Vector2d& p = pixels[n];
    if (!(p.x() >= -0.5 && p.x() < camera_.width - 0.5 && p.y() >= -0.5 &&
          p.y() < camera_.height - 0.5)) {
      continue;
    }
    const Eigen::Vector3d ideal = camera_.intrinsics.K * X;
    const int i = static_cast<int>(std::lround(SampleU(ideal.x() / ideal.z())));
    const int j = static_cast<int>(std::lround(SampleV(ideal.y() / ideal.z())));
    // The nearest surface around the point's sample (a landmark on a silhouette edge shares
    // its sample with the background).
    float nearest = 0;
    for (int dj = -1; dj <= 1; ++dj) {
      for (int di = -1; di <= 1; ++di) {
        const int a = i + di, b = j + dj;
        if (a < 0 || b < 0 || a >= sw || b >= sh) continue;
        nearest = std::max(nearest, inv_depth_[static_cast<size_t>(b) * sw + a]);
      }
    }
    const double surface_z = nearest > 0 ? 1.0 / nearest : INFINITY;
    visible[n] = X.z() <= surface_z * (1 + shading_.occlusion_tolerance) ? 1 : 0;
  }
  return visible;
}

}  // namespace neuropose::sim
