#include "eval/loihi_report.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "eval/report_util.h"

namespace neuropose::eval {
namespace {

using report_util::CentredText;
using report_util::kAxis;
using report_util::kGrid;
using report_util::Text;
using report_util::TextSize;

// ---- Numbers -----------------------------------------------------------------------------

struct Prefix {
  double scale;
  const char* utf8;
  const char* ascii;  // the PNG's Hershey font has no "µ"
};

// The SI prefix that shows `value` with one to three integer digits.
Prefix PrefixFor(double value) {
  static const Prefix kPrefixes[] = {{1e3, "k", "k"},  {1, "", ""},      {1e-3, "m", "m"},
                                     {1e-6, "µ", "u"}, {1e-9, "n", "n"}, {1e-12, "p", "p"}};
  const double magnitude = std::abs(value);
  for (const Prefix& prefix : kPrefixes) {
    // 0.9995: values that %.3g rounds up to 1000 take the next prefix.
    if (magnitude >= 0.9995 * prefix.scale) return prefix;
  }
  return kPrefixes[std::size(kPrefixes) - 1];
}

std::string Si(double value, const std::string& unit, bool ascii) {
  if (!std::isfinite(value)) return "n/a";
  if (value == 0) return absl::StrCat("0 ", unit);
  const Prefix p = PrefixFor(value);
  return absl::StrCat(absl::StrFormat("%.3g ", value / p.scale), ascii ? p.ascii : p.utf8, unit);
}

// The std without the rounding noise of averaging equal values (e.g. 2.8e-14 ms for a chip time
// that every trial shares).
MeanStd Clean(MeanStd v) {
  if (std::abs(v.std) <= 1e-9 * std::abs(v.mean)) v.std = 0;
  return v;
}

// "19.8±1.2 ms": mean and std in the mean's prefix.
std::string SiPm(const MeanStd& value, const std::string& unit, bool ascii) {
  const MeanStd v = Clean(value);
  if (!std::isfinite(v.mean) || !std::isfinite(v.std)) return "n/a";
  if (v.mean == 0 && v.std == 0) return absl::StrCat("0 ", unit);
  const Prefix p = PrefixFor(v.mean == 0 ? v.std : v.mean);
  return absl::StrCat(absl::StrFormat("%.3g", v.mean / p.scale), ascii ? "+/-" : "±",
                      absl::StrFormat("%.2g ", v.std / p.scale), ascii ? p.ascii : p.utf8, unit);
}

std::string Pm(const MeanStd& value, const absl::FormatSpec<double>& format, bool ascii = false) {
  const MeanStd v = Clean(value);
  return absl::StrCat(absl::StrFormat(format, v.mean), ascii ? "+/-" : "±",
                      absl::StrFormat(format, v.std));
}

std::string ProtocolLine(const LoihiReport& report) {
  const IntegerInstanceSetting& s = report.setting;
  return absl::StrCat(report.instances, " integer instances (N = ", s.correspondences, ", ",
                      s.min_outliers, "-", s.max_outliers,
                      " outliers, eps_in = ", absl::StrFormat("%g", s.threshold_px), " px) x ",
                      report.trials, report.trials == 1 ? " trial" : " trials");
}

// ---- Plot --------------------------------------------------------------------------------

constexpr int kWidth = 1500;
constexpr int kHeaderHeight = 80;
constexpr int kPanelHeight = 470;
constexpr int kFooterLine = 20;
constexpr int kMarginLeft = 84;
constexpr int kMarginRight = 22;
constexpr int kMarginTop = 34;
constexpr int kMarginBottom = 84;

struct Bar {
  std::string label;
  size_t colour = 0;
  MeanStd value;
  std::string value_text;
  std::string kind;  // printed under the value; empty for none
};

// One panel of bars in `area`. On a log scale the axis spans whole decades, ticked with `unit`
// and SI prefixes; values <= 0 get no bar (they have no place on it).
void DrawBarPanel(cv::Mat& image, const cv::Rect& area, const std::string& title,
                  const std::vector<Bar>& bars, bool log_scale, const std::string& unit) {
  const cv::Rect plot(area.x + kMarginLeft, area.y + kMarginTop,
                      area.width - kMarginLeft - kMarginRight,
                      area.height - kMarginTop - kMarginBottom);
  // Axis range and the value -> pixel row map.
  double lo = 0, hi = 1;
  if (log_scale) {
    double v_lo = std::numeric_limits<double>::infinity(), v_hi = 0;
    for (const Bar& bar : bars) {
      if (!(bar.value.mean > 0) || !std::isfinite(bar.value.mean)) continue;
      const double low = bar.value.mean - bar.value.std;
      v_lo = std::min(v_lo, low > 0 ? low : bar.value.mean);
      v_hi = std::max(v_hi, bar.value.mean + (std::isfinite(bar.value.std) ? bar.value.std : 0));
    }
    if (!std::isfinite(v_lo)) v_lo = v_hi = 1;
    // A fifth of a decade below the lowest value at least, so its bar has some height.
    lo = std::floor(std::log10(v_lo) - 0.2);
    hi = std::ceil(std::log10(v_hi) - 1e-9);
    if (hi <= lo) hi = lo + 1;
  } else {
    // AUC lives in [0, 1]; show at least [0.9, 1] so a near-perfect method is not magnified.
    double v_lo = 0.9;
    for (const Bar& bar : bars) {
      if (std::isfinite(bar.value.mean)) v_lo = std::min(v_lo, bar.value.mean - bar.value.std);
    }
    const report_util::Axis axis = report_util::NiceAxis(std::clamp(v_lo, 0.0, 1.0), 1.0);
    lo = axis.lo;
    hi = axis.hi;
  }
  const auto py = [&](double v) {
    double fraction = 0;
    if (log_scale) {
      fraction = v > 0 ? (std::log10(v) - lo) / (hi - lo) : 0.0;
    } else {
      fraction = (v - lo) / (hi - lo);
    }
    fraction = std::clamp(fraction, 0.0, 1.0);
    return plot.y + plot.height - static_cast<int>(std::lround(fraction * plot.height));
  };

  CentredText(image, title, plot.x + plot.width / 2, area.y + kMarginTop - 12, 0.62, 2);
  const auto tick = [&](double value, const std::string& label, bool major) {
    const int v = py(value);
    cv::line(image, {plot.x, v}, {plot.x + plot.width, v}, kGrid, 1, cv::LINE_AA);
    cv::line(image, {plot.x - (major ? 5 : 3), v}, {plot.x, v}, kAxis, 1, cv::LINE_AA);
    if (label.empty()) return;
    const cv::Size size = TextSize(label, 0.45, 1);
    Text(image, label, {plot.x - 9 - size.width, v + size.height / 2}, 0.45, 1);
  };
  if (log_scale) {
    for (int e = static_cast<int>(lo); e <= static_cast<int>(hi); ++e) {
      tick(std::pow(10.0, e), Si(std::pow(10.0, e), unit, /*ascii=*/true), true);
      if (e == static_cast<int>(hi)) break;
      for (int k = 2; k <= 9; ++k) tick(k * std::pow(10.0, e), "", false);
    }
  } else {
    const double step = report_util::NiceStep((hi - lo) / 5);
    for (double y = lo; y <= hi + 0.5 * step; y += step)
      tick(y, report_util::TickLabel(y, step), true);
  }
  cv::rectangle(image, plot, kAxis, 1, cv::LINE_AA);

  const int slots = std::max<int>(1, static_cast<int>(bars.size()));
  const double slot = static_cast<double>(plot.width) / slots;
  const int half_bar = static_cast<int>(0.3 * slot);
  for (size_t b = 0; b < bars.size(); ++b) {
    const Bar& bar = bars[b];
    const int u = plot.x + static_cast<int>(std::lround((static_cast<double>(b) + 0.5) * slot));
    const cv::Scalar colour = report_util::MethodColour(bar.colour);
    const bool drawable = std::isfinite(bar.value.mean) && (!log_scale || bar.value.mean > 0);
    if (drawable) {
      const int top = py(bar.value.mean);
      cv::rectangle(image, {u - half_bar, top}, {u + half_bar, plot.y + plot.height - 1}, colour,
                    cv::FILLED, cv::LINE_AA);
      if (bar.value.std > 0 && std::isfinite(bar.value.std)) {
        const double low = bar.value.mean - bar.value.std;
        const int upper = py(bar.value.mean + bar.value.std);
        const int lower = log_scale && low <= 0 ? plot.y + plot.height : py(low);
        cv::line(image, {u, upper}, {u, lower}, report_util::kBlack, 1, cv::LINE_AA);
        cv::line(image, {u - 6, upper}, {u + 6, upper}, report_util::kBlack, 1, cv::LINE_AA);
        cv::line(image, {u - 6, lower}, {u + 6, lower}, report_util::kBlack, 1, cv::LINE_AA);
      }
    }
    const int below = plot.y + plot.height;
    CentredText(image, bar.label, u, below + 22, 0.55, 2, colour);
    CentredText(image, drawable ? bar.value_text : "n/a", u, below + 44, 0.45, 1);
    if (!bar.kind.empty()) CentredText(image, bar.kind, u, below + 64, 0.45, 1, kAxis);
  }
}

}  // namespace

std::string FormatLoihiTable(const LoihiReport& report) {
  std::string out = absl::StrCat("== eval loihi: ", ProtocolLine(report), ", seed ", report.seed,
                                 "; mean±std over trials ==\n");
  std::vector<std::vector<std::string>> cells = {{"method", "AUC", "rot err (deg)", "median rot",
                                                  "trans err", "runtime/solve", "runtime is",
                                                  "power", "power is", "energy/solve", "failures"}};
  for (const LoihiMethodResult& m : report.methods) {
    cells.push_back({m.method, Pm(m.auc, "%.4f"), Pm(m.rotation_error_deg, "%.3f"),
                     absl::StrFormat("%.3f", m.median_rotation_error_deg),
                     Pm(m.translation_error, "%.3g"), SiPm(m.runtime_s.value, "s", false),
                     m.runtime_s.kind, SiPm(m.power_w.value, "W", false), m.power_w.kind,
                     SiPm(m.energy_j.value, "J", false), absl::StrCat(m.failures, "/", m.solves)});
  }
  absl::StrAppend(&out, report_util::FormatColumns(cells));
  absl::StrAppend(&out, "sources:\n");
  for (const LoihiMethodResult& m : report.methods) {
    absl::StrAppend(&out, "  ", m.method, " (", m.backend, "):\n");
    if (m.on_chip) {
      absl::StrAppend(&out,
                      "    runtime, power, energy: modeled by the chip energy and latency model, "
                      "profile ",
                      m.profile, " (chip time; dynamic power and energy)\n");
      absl::StrAppend(&out, "    chip: ", absl::StrFormat("%.1f", m.mean_cores), " cores (",
                      absl::StrFormat("%.0f", m.mean_lanes), " hypothesis lanes), ",
                      absl::StrFormat("%.0f", m.mean_time_steps), " time steps and ",
                      Si(m.mean_static_energy_j, "J", false),
                      " static energy per solve (not in the power); ", m.saturations,
                      " saturations, ", m.wraps, " wraps, ", m.weight_clips,
                      " weight clips in all\n");
      absl::StrAppend(&out, "    host: emulating took ", SiPm(m.host_wall_s, "s", false),
                      " wall time per solve\n");
    } else {
      absl::StrAppend(&out, "    runtime: ", m.runtime_s.source, "\n");
      absl::StrAppend(&out, "    energy, power: ", m.host_energy_source, "\n");
    }
    if (m.failures > 0) absl::StrAppend(&out, "    first failure: ", m.first_failure, "\n");
  }
  absl::StrAppend(&out,
                  "  CPU power is the meter's energy over the solve's wall time (one busy core, "
                  "not idle-subtracted as the paper's P_total - P_static); chip power is the "
                  "model's dynamic power.\n");
  return out;
}

nlohmann::json LoihiReportToJson(const LoihiReport& report) {
  // nlohmann writes null for NaN and infinities; say so explicitly rather than rely on it.
  const auto number = [](double v) -> nlohmann::json {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
  const auto mean_std = [&](const MeanStd& v) {
    return nlohmann::json{{"mean", number(v.mean)}, {"std", number(v.std)}};
  };
  const auto cost = [&](const CostFigure& c) {
    return nlohmann::json{{"mean", number(c.value.mean)},
                          {"std", number(c.value.std)},
                          {"kind", c.kind},
                          {"source", c.source}};
  };
  const IntegerInstanceSetting& s = report.setting;
  nlohmann::json instances = nlohmann::json::array();
  for (const IntegerInstanceSummary& i : report.instance_summaries) {
    instances.push_back(
        {{"outliers", i.outliers},
         {"rotation_deg", number(i.rotation_deg)},
         {"translation", {i.translation.x(), i.translation.y(), i.translation.z()}}});
  }
  nlohmann::json methods = nlohmann::json::array();
  for (const LoihiMethodResult& m : report.methods) {
    nlohmann::json method = {
        {"method", m.method},
        {"backend", m.backend},
        {"on_chip", m.on_chip},
        {"profile", m.profile},
        {"auc", mean_std(m.auc)},
        {"rotation_error_deg", mean_std(m.rotation_error_deg)},
        {"translation_error", mean_std(m.translation_error)},
        {"median_rotation_error_deg", number(m.median_rotation_error_deg)},
        {"fraction_rotation_below_1deg", number(m.fraction_rotation_below_1deg)},
        {"runtime_s", cost(m.runtime_s)},
        {"power_w", cost(m.power_w)},
        {"energy_j", cost(m.energy_j)},
        {"host", {{"wall_s", mean_std(m.host_wall_s)}, {"energy_source", m.host_energy_source}}},
        {"solves", m.solves},
        {"failures", m.failures},
        {"first_failure", m.first_failure}};
    if (m.on_chip) {
      method["chip"] = {{"cores", number(m.mean_cores)},
                        {"lanes", number(m.mean_lanes)},
                        {"time_steps", number(m.mean_time_steps)},
                        {"static_energy_j", number(m.mean_static_energy_j)},
                        {"saturations", m.saturations},
                        {"wraps", m.wraps},
                        {"weight_clips", m.weight_clips}};
    }
    methods.push_back(std::move(method));
  }
  return {{"experiment", "loihi"},
          {"config",
           {{"instances", report.instances},
            {"trials", report.trials},
            {"seed", report.seed},
            {"setting",
             {{"correspondences", s.correspondences},
              {"half_side", s.half_side},
              {"focal_px", s.focal_px},
              {"cx", s.cx},
              {"cy", s.cy},
              {"width", s.width},
              {"height", s.height},
              {"max_lateral", s.max_lateral},
              {"min_depth", s.min_depth},
              {"max_depth", s.max_depth},
              {"max_rotation_deg", s.max_rotation_deg},
              {"min_outliers", s.min_outliers},
              {"max_outliers", s.max_outliers},
              {"outlier_min_px", s.outlier_min_px},
              {"outlier_max_px", s.outlier_max_px},
              {"threshold_px", s.threshold_px}}}}},
          {"instances", instances},
          {"methods", methods}};
}

absl::Status WriteLoihiPlotPng(const LoihiReport& report, const std::string& path) {
  if (report.methods.empty()) return absl::InvalidArgumentError("empty report: nothing to plot");
  const int footer = kFooterLine * (static_cast<int>(report.methods.size()) + 1) + 14;
  cv::Mat image(kHeaderHeight + kPanelHeight + footer, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  CentredText(image, "NeuroPnP on Loihi 2 (emulated, modeled cost) vs the CPU", kWidth / 2, 32, 0.9,
              2);
  CentredText(image, absl::StrCat(ProtocolLine(report), "; mean +/- std over trials"), kWidth / 2,
              62, 0.6, 1);

  std::vector<Bar> auc, power, runtime;
  for (size_t m = 0; m < report.methods.size(); ++m) {
    const LoihiMethodResult& r = report.methods[m];
    auc.push_back({r.method, m, r.auc, Pm(r.auc, "%.3f", /*ascii=*/true), ""});
    // Means only under the log panels: the error bars show the spread, and "±std" in SI units
    // would not fit under a bar.
    power.push_back(
        {r.method, m, r.power_w.value, Si(r.power_w.value.mean, "W", true), r.power_w.kind});
    runtime.push_back(
        {r.method, m, r.runtime_s.value, Si(r.runtime_s.value.mean, "s", true), r.runtime_s.kind});
  }
  const int panel_width = kWidth / 3;
  DrawBarPanel(image, {0, kHeaderHeight, panel_width, kPanelHeight}, "AUC (inlier/outlier)", auc,
               false, "");
  DrawBarPanel(image, {panel_width, kHeaderHeight, panel_width, kPanelHeight},
               "Power (W, log scale)", power, true, "W");
  DrawBarPanel(image, {2 * panel_width, kHeaderHeight, panel_width, kPanelHeight},
               "Runtime per solve (s, log scale)", runtime, true, "s");

  int y = kHeaderHeight + kPanelHeight + kFooterLine;
  cv::line(image, {10, y - kFooterLine + 4}, {kWidth - 10, y - kFooterLine + 4}, kGrid, 1);
  for (size_t m = 0; m < report.methods.size(); ++m) {
    const LoihiMethodResult& r = report.methods[m];
    const std::string line =
        r.on_chip ? absl::StrCat(r.method,
                                 ": runtime and power modeled by the chip energy and latency "
                                 "model, profile ",
                                 r.profile, " (chip time; dynamic power, static excluded)")
                  : absl::StrCat(r.method, ": runtime ", r.runtime_s.source, "; power ",
                                 r.host_energy_source);
    Text(image, line, {14, y}, 0.42, 1, report_util::MethodColour(m));
    y += kFooterLine;
  }
  Text(image,
       "CPU power: energy over the solve's wall time, not idle-subtracted; chip power: the "
       "model's dynamic power (static excluded).",
       {14, y}, 0.42, 1, kAxis);
  return report_util::WritePng(image, path);
}

}  // namespace neuropose::eval
