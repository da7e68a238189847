#include "cli/stack_image.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "base/status_macros.h"
#include "io/output_file.h"

namespace neuropose::cli {

float SaturationCount(const events::EventStack& stack, double percentile) {
  std::vector<float> nonzero;
  for (float v : stack.data) {
    if (v > 0) nonzero.push_back(v);
  }
  if (nonzero.empty()) return 1.0f;
  // Nearest rank: the smallest count with at least `percentile` % of them at or below it.
  const double q = std::clamp(percentile, 0.0, 100.0) / 100.0;
  const double rank = std::ceil(q * static_cast<double>(nonzero.size()));
  const size_t k = std::min(nonzero.size() - 1, static_cast<size_t>(std::max(rank, 1.0)) - 1);
  std::nth_element(nonzero.begin(), nonzero.begin() + static_cast<std::ptrdiff_t>(k),
                   nonzero.end());
  return std::max(1.0f, nonzero[k]);
}

cv::Mat DrawStack(const events::EventStack& stack, const StackImageOptions& options) {
  const int sep = std::max(0, options.separator_px);
  const int w = stack.width;
  const int h = stack.height;
  const int frames = stack.frames;
  cv::Mat image(h, frames * w + (frames - 1) * sep, CV_8UC3, cv::Scalar(0, 0, 0));
  const float scale = 255.0f / SaturationCount(stack, options.saturation_percentile);
  auto level = [scale](float count) {
    return static_cast<uint8_t>(std::lround(std::min(255.0f, count * scale)));
  };
  for (int j = 0; j < frames; ++j) {
    const int x0 = j * (w + sep);
    if (j > 0 && sep > 0) {
      image(cv::Rect(x0 - sep, 0, sep, h)).setTo(cv::Scalar(96, 96, 96));
    }
    for (int y = 0; y < h; ++y) {
      cv::Vec3b* row = image.ptr<cv::Vec3b>(y) + x0;
      for (int x = 0; x < w; ++x) {
        const float on = stack.at(j, events::EventStack::kOn, y, x);
        const float off = stack.at(j, events::EventStack::kOff, y, x);
        if (on == 0 && off == 0) continue;
        const uint8_t g = level(on);
        const uint8_t m = level(off);
        row[x] = cv::Vec3b(m, g, m);  // BGR: OFF adds blue and red (magenta), ON green
      }
    }
  }
  return image;
}

absl::Status WriteImage(const cv::Mat& image, const std::string& path) {
  if (!cv::haveImageWriter(path)) {
    return absl::InvalidArgumentError("cannot write " + path +
                                      ": no image format for that name (use .png)");
  }
  const size_t dot = path.rfind('.');
  std::vector<uchar> encoded;
  try {
    if (dot == std::string::npos || !cv::imencode(path.substr(dot), image, encoded)) {
      return absl::InvalidArgumentError("cannot encode an image for " + path);
    }
  } catch (const std::exception& e) {
    std::string what = e.what();
    std::replace(what.begin(), what.end(), '\n', ' ');
    return absl::InvalidArgumentError("cannot write " + path + ": " + what);
  }
  // Through a temporary file: a failed write leaves whatever `path` was.
  ASSIGN_OR_RETURN(std::unique_ptr<io::OutputFile> out, io::OutputFile::Open(path));
  out->stream().write(reinterpret_cast<const char*>(encoded.data()),
                      static_cast<std::streamsize>(encoded.size()));
  return out->Commit();
}

}  // namespace neuropose::cli
