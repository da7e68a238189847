#include "eval/report_util.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/status_macros.h"
#include "io/output_file.h"

namespace neuropose::eval::report_util {

size_t DisplayWidth(const std::string& text) {
  return static_cast<size_t>(
      std::count_if(text.begin(), text.end(), [](char c) { return (c & 0xC0) != 0x80; }));
}

std::string PadRight(const std::string& text, size_t width) {
  const size_t w = DisplayWidth(text);
  return w >= width ? text : text + std::string(width - w, ' ');
}

std::string PadLeft(const std::string& text, size_t width) {
  const size_t w = DisplayWidth(text);
  return w >= width ? text : std::string(width - w, ' ') + text;
}

std::string FormatColumns(const std::vector<std::vector<std::string>>& cells) {
  std::vector<size_t> widths;
  for (const auto& line : cells) {
    if (widths.size() < line.size()) widths.resize(line.size(), 0);
    for (size_t c = 0; c < line.size(); ++c) {
      widths[c] = std::max(widths[c], DisplayWidth(line[c]));
    }
  }
  std::string out;
  for (size_t r = 0; r < cells.size(); ++r) {
    std::string line;
    for (size_t c = 0; c < cells[r].size(); ++c) {
      absl::StrAppend(&line, c == 0 ? "" : "  ",
                      c == 0 ? PadRight(cells[r][c], widths[c]) : PadLeft(cells[r][c], widths[c]));
    }
    absl::StrAppend(&out, line, "\n");
    if (r == 0) absl::StrAppend(&out, std::string(DisplayWidth(line), '-'), "\n");
  }
  return out;
}

cv::Scalar MethodColour(size_t index) {
  static const cv::Scalar kColours[] = {
      {180, 119, 31}, {14, 127, 255},  {44, 160, 44},   {40, 39, 214},  {189, 103, 148},
      {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};
  return kColours[index % (sizeof(kColours) / sizeof(kColours[0]))];
}

void Text(cv::Mat& image, const std::string& text, cv::Point origin, double scale, int thickness,
          const cv::Scalar& colour) {
  cv::putText(image, text, origin, kFont, scale, colour, thickness, cv::LINE_AA);
}

cv::Size TextSize(const std::string& text, double scale, int thickness) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline);
}

void CentredText(cv::Mat& image, const std::string& text, int centre_x, int baseline_y,
                 double scale, int thickness, const cv::Scalar& colour) {
  Text(image, text, {centre_x - TextSize(text, scale, thickness).width / 2, baseline_y}, scale,
       thickness, colour);
}

double NiceStep(double rough) {
  const double power = std::pow(10.0, std::floor(std::log10(rough)));
  const double fraction = rough / power;
  const double nice = fraction < 1.5 ? 1 : fraction < 3.5 ? 2 : fraction < 7.5 ? 5 : 10;
  return nice * power;
}

Axis NiceAxis(double lo, double hi) {
  if (!(hi > lo)) hi = lo + (lo == 0 ? 1.0 : std::abs(lo) * 0.1);
  Axis axis;
  axis.step = NiceStep((hi - lo) / 5);
  axis.lo = std::floor(lo / axis.step + 1e-9) * axis.step;
  axis.hi = std::ceil(hi / axis.step - 1e-9) * axis.step;
  return axis;
}

std::string TickLabel(double value, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  return absl::StrFormat("%.*f", decimals, std::abs(value) < step * 1e-6 ? 0.0 : value);
}

absl::Status WritePng(const cv::Mat& image, const std::string& path) {
  // Encode in memory and write ourselves: PNG whatever the extension, and a clean status
  // instead of cv::imwrite's stderr warning when the file cannot be opened.
  std::vector<uchar> png;
  try {
    if (!cv::imencode(".png", image, png)) return absl::InternalError("PNG encoding failed");
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("PNG encoding failed: ", e.what()));
  }
  // Through a temporary file: a failed write leaves whatever `path` was.
  ASSIGN_OR_RETURN(std::unique_ptr<io::OutputFile> file, io::OutputFile::Open(path));
  file->stream().write(reinterpret_cast<const char*>(png.data()),
                       static_cast<std::streamsize>(png.size()));
  return file->Commit();
}

}  // namespace neuropose::eval::report_util
