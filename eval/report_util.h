// Helpers the experiment reports share (eval pnp's report.cc, eval loihi's loihi_report.cc):
// aligned plain-text tables, OpenCV drawing of text and axes, and writing a PNG with a status.
// Internal to neuropose_eval: it exposes OpenCV types, which the library links privately.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/status/status.h"

namespace neuropose::eval::report_util {

// ---- Tables ------------------------------------------------------------------------------

// Display width in code points, so "±" (two UTF-8 bytes) pads like one character.
size_t DisplayWidth(const std::string& text);
std::string PadRight(const std::string& text, size_t width);
std::string PadLeft(const std::string& text, size_t width);

// Lines of aligned columns, the first row a header underlined with dashes; the first column
// flush left (text), the others flush right (numbers). Every line ends in '\n'.
std::string FormatColumns(const std::vector<std::vector<std::string>>& cells);

// ---- Drawing -----------------------------------------------------------------------------

inline constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
inline const cv::Scalar kBlack(0, 0, 0);
inline const cv::Scalar kGrid(225, 225, 225);
inline const cv::Scalar kAxis(90, 90, 90);

// Tableau-10 in BGR: distinct and colour-blind-friendly enough for a handful of methods.
cv::Scalar MethodColour(size_t index);

void Text(cv::Mat& image, const std::string& text, cv::Point origin, double scale, int thickness,
          const cv::Scalar& colour = kBlack);
cv::Size TextSize(const std::string& text, double scale, int thickness);
void CentredText(cv::Mat& image, const std::string& text, int centre_x, int baseline_y,
                 double scale, int thickness, const cv::Scalar& colour = kBlack);

// 1, 2 or 5 times a power of ten, near `rough`.
double NiceStep(double rough);

struct Axis {
  double lo = 0;
  double hi = 1;
  double step = 0.2;
};
// A linear axis covering [lo, hi] with about five nice steps.
Axis NiceAxis(double lo, double hi);
// `value` with as many decimals as `step` needs.
std::string TickLabel(double value, double step);

// Encodes `image` as PNG (whatever the path's extension) and writes it: INTERNAL when encoding
// fails, UNAVAILABLE when the file cannot be written (e.g. a missing directory), rather than
// cv::imwrite's warning on stderr.
absl::Status WritePng(const cv::Mat& image, const std::string& path);

}  // namespace neuropose::eval::report_util
