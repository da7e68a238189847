#include "eval/report.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "eval/report_util.h"

namespace neuropose::eval {
namespace {

using report_util::Axis;
using report_util::CentredText;
using report_util::kAxis;
using report_util::kGrid;
using report_util::MethodColour;
using report_util::NiceAxis;
using report_util::Text;
using report_util::TextSize;
using report_util::TickLabel;

// ---- Table -------------------------------------------------------------------------------

std::string Pm(const MeanStd& value, const absl::FormatSpec<double>& format) {
  return absl::StrCat(absl::StrFormat(format, value.mean), "±", absl::StrFormat(format, value.std));
}

// Consecutive rows of one object (rows are ordered by object).
std::vector<std::vector<const ExperimentRow*>> ObjectBlocks(const ExperimentReport& report) {
  std::vector<std::vector<const ExperimentRow*>> blocks;
  for (const ExperimentRow& row : report.rows) {
    if (blocks.empty() || blocks.back().front()->object != row.object ||
        blocks.back().front()->setting != row.setting) {
      blocks.emplace_back();
    }
    blocks.back().push_back(&row);
  }
  return blocks;
}

std::string Unit(const ExperimentRow& row) {
  return row.length_unit.empty() ? "units" : row.length_unit;
}

// ---- Plot --------------------------------------------------------------------------------

constexpr int kWidth = 1500;
constexpr int kHeaderHeight = 90;
constexpr int kObjectTitleHeight = 34;
constexpr int kPanelHeight = 380;
constexpr int kMarginLeft = 78;
constexpr int kMarginRight = 22;
constexpr int kMarginTop = 34;
constexpr int kMarginBottom = 52;

struct Series {
  size_t method_index = 0;
  std::vector<double> x;  // outliers, %
  std::vector<MeanStd> y;
};

// One panel in `area` (the whole panel, titles included).
void DrawPanel(cv::Mat& image, const cv::Rect& area, const std::string& title,
               const std::vector<Series>& series, bool errors_from_zero, bool is_auc,
               size_t method_count) {
  const cv::Rect plot(area.x + kMarginLeft, area.y + kMarginTop,
                      area.width - kMarginLeft - kMarginRight,
                      area.height - kMarginTop - kMarginBottom);
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  double y_lo = x_lo, y_hi = -x_lo;
  for (const Series& s : series) {
    for (size_t k = 0; k < s.x.size(); ++k) {
      x_lo = std::min(x_lo, s.x[k]);
      x_hi = std::max(x_hi, s.x[k]);
      if (!std::isfinite(s.y[k].mean) || !std::isfinite(s.y[k].std)) continue;
      y_lo = std::min(y_lo, s.y[k].mean - s.y[k].std);
      y_hi = std::max(y_hi, s.y[k].mean + s.y[k].std);
    }
  }
  if (!std::isfinite(y_lo)) {
    y_lo = 0;
    y_hi = 1;
  }
  if (errors_from_zero) y_lo = 0;
  if (is_auc) {
    // AUC lives in [0, 1]; show at least [0.9, 1] so a near-perfect method is not magnified.
    y_hi = 1.0;
    y_lo = std::clamp(std::min(y_lo, 0.9), 0.0, 1.0);
  }
  const Axis y_axis = NiceAxis(y_lo, y_hi);
  const double x_pad = x_hi > x_lo ? 0.08 * (x_hi - x_lo) : 10.0;
  const double x_min = x_lo - x_pad, x_max = x_hi + x_pad;
  const auto px = [&](double x) {
    return plot.x + static_cast<int>(std::lround((x - x_min) / (x_max - x_min) * plot.width));
  };
  const auto py = [&](double y) {
    const double clamped = std::clamp(y, y_axis.lo, y_axis.hi);
    return plot.y + plot.height -
           static_cast<int>(
               std::lround((clamped - y_axis.lo) / (y_axis.hi - y_axis.lo) * plot.height));
  };

  CentredText(image, title, plot.x + plot.width / 2, area.y + kMarginTop - 12, 0.62, 2);
  // Horizontal grid and y ticks.
  for (double y = y_axis.lo; y <= y_axis.hi + 0.5 * y_axis.step; y += y_axis.step) {
    const int v = py(y);
    cv::line(image, {plot.x, v}, {plot.x + plot.width, v}, kGrid, 1, cv::LINE_AA);
    cv::line(image, {plot.x - 5, v}, {plot.x, v}, kAxis, 1, cv::LINE_AA);
    const std::string label = TickLabel(y, y_axis.step);
    const cv::Size size = TextSize(label, 0.45, 1);
    Text(image, label, {plot.x - 9 - size.width, v + size.height / 2}, 0.45, 1);
  }
  // x ticks at the measured outlier percentages.
  std::vector<double> ticks;
  for (const Series& s : series) ticks.insert(ticks.end(), s.x.begin(), s.x.end());
  std::sort(ticks.begin(), ticks.end());
  ticks.erase(std::unique(ticks.begin(), ticks.end()), ticks.end());
  for (const double x : ticks) {
    const int u = px(x);
    cv::line(image, {u, plot.y + plot.height}, {u, plot.y + plot.height + 5}, kAxis, 1,
             cv::LINE_AA);
    CentredText(image, absl::StrFormat("%g", x), u, plot.y + plot.height + 22, 0.45, 1);
  }
  CentredText(image, "outliers (%)", plot.x + plot.width / 2, plot.y + plot.height + 44, 0.5, 1);
  cv::rectangle(image, plot, kAxis, 1, cv::LINE_AA);

  for (const Series& s : series) {
    const cv::Scalar colour = MethodColour(s.method_index);
    // Spread the methods a few pixels apart so their error bars do not hide each other.
    const int offset = static_cast<int>(std::lround(
        (static_cast<double>(s.method_index) - 0.5 * static_cast<double>(method_count - 1)) * 6));
    std::vector<cv::Point> points;
    for (size_t k = 0; k < s.x.size(); ++k) {
      if (!std::isfinite(s.y[k].mean)) continue;
      const int u = px(s.x[k]) + offset;
      points.emplace_back(u, py(s.y[k].mean));
      if (s.y[k].std > 0 && std::isfinite(s.y[k].std)) {
        const int top = py(s.y[k].mean + s.y[k].std), bottom = py(s.y[k].mean - s.y[k].std);
        cv::line(image, {u, top}, {u, bottom}, colour, 1, cv::LINE_AA);
        cv::line(image, {u - 4, top}, {u + 4, top}, colour, 1, cv::LINE_AA);
        cv::line(image, {u - 4, bottom}, {u + 4, bottom}, colour, 1, cv::LINE_AA);
      }
    }
    if (points.size() > 1) cv::polylines(image, points, false, colour, 2, cv::LINE_AA);
    for (const cv::Point& p : points) cv::circle(image, p, 4, colour, cv::FILLED, cv::LINE_AA);
  }
}

}  // namespace

std::string FormatTable(const ExperimentReport& report) {
  std::string out;
  for (const auto& block : ObjectBlocks(report)) {
    const ExperimentRow& first = *block.front();
    const std::string unit = Unit(first);
    const int runs = static_cast<int>(first.stats.per_run.size());
    absl::StrAppend(&out, "== ", first.object, " (setting ", first.setting, "; mean±std over ",
                    runs, " runs; translation in ", unit, ") ==\n");
    const std::vector<std::string> header = {"method",
                                             "eta",
                                             "AUC",
                                             "rot err (deg)",
                                             absl::StrCat("trans err (", unit, ")"),
                                             "rel trans err",
                                             "median rot",
                                             "<1deg",
                                             "ms/solve",
                                             "failures",
                                             "cov95"};
    std::vector<std::vector<std::string>> cells = {header};
    for (const ExperimentRow* row : block) {
      const RowStats& s = row->stats;
      cells.push_back({row->method, absl::StrFormat("%g%%", 100 * row->outlier_ratio),
                       Pm(s.auc, "%.4f"), Pm(s.rotation_error_deg, "%.3f"),
                       Pm(s.translation_error, "%.4g"), Pm(s.relative_translation_error, "%.2e"),
                       absl::StrFormat("%.3f", s.median_rotation_error_deg),
                       absl::StrFormat("%.0f%%", 100 * s.fraction_rotation_below_1deg),
                       absl::StrFormat("%.3f", s.mean_time_ms),
                       absl::StrCat(s.failures, "/", s.solves),
                       s.with_covariance > 0 ? absl::StrFormat("%.0f%%", 100 * s.coverage95)
                                             : std::string("-")});
    }
    absl::StrAppend(&out, report_util::FormatColumns(cells));
    for (const ExperimentRow* row : block) {
      if (row->stats.failures > 0) {
        absl::StrAppend(&out, "  first failure of ", row->method, " at eta ",
                        absl::StrFormat("%g", row->outlier_ratio), ": ", row->stats.first_failure,
                        "\n");
      }
    }
    absl::StrAppend(&out, "\n");
  }
  return out;
}

nlohmann::json ReportToJson(const ExperimentReport& report, const ExperimentConfig& config) {
  // nlohmann writes null for NaN and infinities; say so explicitly rather than rely on it.
  const auto number = [](double v) -> nlohmann::json {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
  const auto mean_std = [&](const MeanStd& v) {
    return nlohmann::json{{"mean", number(v.mean)}, {"std", number(v.std)}};
  };
  nlohmann::json rows = nlohmann::json::array();
  for (const ExperimentRow& row : report.rows) {
    const RowStats& s = row.stats;
    nlohmann::json per_run = nlohmann::json::array();
    for (const SolveMetrics& m : s.per_run) {
      per_run.push_back({{"auc", number(m.auc)},
                         {"rotation_error_deg", number(m.rotation_error_deg)},
                         {"translation_error", number(m.translation_error)},
                         {"relative_translation_error", number(m.relative_translation_error)},
                         {"time_ms", number(m.time_ms)}});
    }
    rows.push_back({{"object", row.object},
                    {"setting", row.setting},
                    {"length_unit", row.length_unit},
                    {"method", row.method},
                    {"backend", row.backend},
                    {"outlier_ratio", row.outlier_ratio},
                    {"auc", mean_std(s.auc)},
                    {"rotation_error_deg", mean_std(s.rotation_error_deg)},
                    {"translation_error", mean_std(s.translation_error)},
                    {"relative_translation_error", mean_std(s.relative_translation_error)},
                    {"time_ms", mean_std(s.time_ms)},
                    {"median_rotation_error_deg", number(s.median_rotation_error_deg)},
                    {"mean_time_ms", number(s.mean_time_ms)},
                    {"fraction_rotation_below_1deg", number(s.fraction_rotation_below_1deg)},
                    {"solves", s.solves},
                    {"failures", s.failures},
                    {"first_failure", s.first_failure},
                    {"with_covariance", s.with_covariance},
                    {"coverage95", number(s.coverage95)},
                    {"median_mahalanobis2", number(s.median_mahalanobis2)},
                    {"per_run", per_run}});
  }
  return {{"config",
           {{"outlier_ratios", config.outlier_ratios},
            {"instances_per_object", config.instances_per_object},
            {"runs", config.runs},
            {"seed", config.seed},
            {"threads", config.threads}}},
          {"rows", rows}};
}

absl::Status WritePlotPng(const ExperimentReport& report, const std::string& path) {
  if (report.rows.empty()) return absl::InvalidArgumentError("empty report: nothing to plot");
  const auto blocks = ObjectBlocks(report);
  std::vector<std::string> methods;  // legend order: first appearance
  for (const ExperimentRow& row : report.rows) {
    if (std::find(methods.begin(), methods.end(), row.method) == methods.end()) {
      methods.push_back(row.method);
    }
  }
  const int height =
      kHeaderHeight + static_cast<int>(blocks.size()) * (kObjectTitleHeight + kPanelHeight) + 10;
  cv::Mat image(height, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));

  const int runs = static_cast<int>(report.rows.front().stats.per_run.size());
  CentredText(image,
              absl::StrCat("Robust PnP under outliers: mean +/- std over ", runs,
                           runs == 1 ? " run" : " runs"),
              kWidth / 2, 34, 0.9, 2);
  // Legend: a centred row of (line, marker, label).
  int legend_width = 0;
  for (const std::string& label : methods) legend_width += 40 + TextSize(label, 0.6, 1).width + 30;
  int x = std::max(10, (kWidth - legend_width) / 2);
  for (size_t m = 0; m < methods.size(); ++m) {
    const cv::Scalar colour = MethodColour(m);
    cv::line(image, {x, 66}, {x + 32, 66}, colour, 2, cv::LINE_AA);
    cv::circle(image, {x + 16, 66}, 4, colour, cv::FILLED, cv::LINE_AA);
    Text(image, methods[m], {x + 40, 72}, 0.6, 1);
    x += 40 + TextSize(methods[m], 0.6, 1).width + 30;
  }

  const int panel_width = kWidth / 3;
  for (size_t b = 0; b < blocks.size(); ++b) {
    const ExperimentRow& first = *blocks[b].front();
    const int top = kHeaderHeight + static_cast<int>(b) * (kObjectTitleHeight + kPanelHeight);
    cv::line(image, {10, top + 2}, {kWidth - 10, top + 2}, kGrid, 1);
    CentredText(image, absl::StrCat(first.object, "  (setting ", first.setting, ")"), kWidth / 2,
                top + 25, 0.7, 2);
    // Series per method, in legend order.
    std::vector<Series> auc, rotation, translation;
    for (size_t m = 0; m < methods.size(); ++m) {
      Series s;
      s.method_index = m;
      Series r = s, t = s;
      for (const ExperimentRow* row : blocks[b]) {
        if (row->method != methods[m]) continue;
        const double percent = 100 * row->outlier_ratio;
        s.x.push_back(percent);
        r.x.push_back(percent);
        t.x.push_back(percent);
        s.y.push_back(row->stats.auc);
        r.y.push_back(row->stats.rotation_error_deg);
        t.y.push_back(row->stats.translation_error);
      }
      if (s.x.empty()) continue;
      auc.push_back(std::move(s));
      rotation.push_back(std::move(r));
      translation.push_back(std::move(t));
    }
    const int panel_top = top + kObjectTitleHeight;
    DrawPanel(image, {0, panel_top, panel_width, kPanelHeight}, "AUC (inlier/outlier)", auc, false,
              true, methods.size());
    DrawPanel(image, {panel_width, panel_top, panel_width, kPanelHeight}, "Rotation error (deg)",
              rotation, true, false, methods.size());
    DrawPanel(image, {2 * panel_width, panel_top, panel_width, kPanelHeight},
              absl::StrCat("Translation error (", Unit(first), ")"), translation, true, false,
              methods.size());
  }

  return report_util::WritePng(image, path);
}

}  // namespace neuropose::eval
