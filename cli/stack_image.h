// An event stack drawn for a person: its J frames side by side, left (oldest) to right, on a
// black background, ON events green and OFF events magenta (both at one pixel: white-ish), the
// brightness proportional to the count and saturated at a percentile of the non-zero counts;
// frames parted by a thin grey separator.
#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "events/event_stack.h"

namespace neuropose::cli {

struct StackImageOptions {
  int separator_px = 2;
  // Counts at or above this percentile of the stack's non-zero counts are drawn at full
  // brightness.
  double saturation_percentile = 99.0;
};

// J·W + (J - 1)·separator_px wide, H high, 8-bit BGR.
cv::Mat DrawStack(const events::EventStack& stack, const StackImageOptions& options = {});

// The count drawn at full brightness (>= 1).
float SaturationCount(const events::EventStack& stack, double percentile);

// Writes the image (the format from the name, e.g. .png); the error names the file.
absl::Status WriteImage(const cv::Mat& image, const std::string& path);

}  // namespace neuropose::cli
