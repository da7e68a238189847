#include "sim/contrast_event_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"

namespace neuropose::sim {
namespace {

// v2e's floor on a mismatched threshold: a pixel with C near 0 would fire without end.
constexpr double kMinThreshold = 0.01;
constexpr int64_t kNoEvent = std::numeric_limits<int64_t>::min() / 2;

bool NonNegativeFinite(double x) { return std::isfinite(x) && x >= 0; }

}  // namespace

double LinLog(double intensity) {
  static const double log_knee = std::log(kLinLogKnee);
  if (intensity >= kLinLogKnee) return std::log(intensity);
  return log_knee + (intensity - kLinLogKnee) / kLinLogKnee;
}

ContrastModelOptions ContrastModelOptions::Noisy() {
  ContrastModelOptions options;
  options.threshold_sigma = 0.05;
  options.leak_rate_hz = 0.1;
  options.shot_noise_rate_hz = 5.0;
  options.refractory_us = 10'000;
  return options;
}

absl::Status ValidateContrastModelOptions(const ContrastModelOptions& o) {
  // Upper bounds far past any sensor (v2e's presets: thresholds 0.2-0.5, sigmas below 0.1,
  // leak and shot noise below 10 Hz per pixel) and short of rates whose events alone would
  // not fit in memory (1e9 Hz leak per pixel).
  constexpr double kMaxThreshold = 100, kMaxSigma = 10, kMaxRateHz = 1000;
  constexpr int64_t kMaxRefractoryUs = 10'000'000;
  if (!(std::isfinite(o.threshold_on) && o.threshold_on >= kMinThreshold) ||
      !(std::isfinite(o.threshold_off) && o.threshold_off >= kMinThreshold) ||
      o.threshold_on > kMaxThreshold || o.threshold_off > kMaxThreshold) {
    return absl::InvalidArgumentError(
        absl::StrCat("contrast thresholds must be ", kMinThreshold, "..", kMaxThreshold));
  }
  if (!NonNegativeFinite(o.threshold_sigma) || !NonNegativeFinite(o.threshold_crossing_sigma) ||
      o.threshold_sigma > kMaxSigma || o.threshold_crossing_sigma > kMaxSigma) {
    return absl::InvalidArgumentError(absl::StrCat("threshold sigmas must be 0..", kMaxSigma));
  }
  if (o.refractory_us < 0 || o.refractory_us > kMaxRefractoryUs) {
    return absl::InvalidArgumentError(absl::StrCat("refractory_us must be 0..", kMaxRefractoryUs));
  }
  if (!NonNegativeFinite(o.leak_rate_hz) || !NonNegativeFinite(o.leak_jitter) ||
      !NonNegativeFinite(o.shot_noise_rate_hz) || o.leak_rate_hz > kMaxRateHz ||
      o.shot_noise_rate_hz > kMaxRateHz || o.leak_jitter > kMaxSigma) {
    return absl::InvalidArgumentError(absl::StrCat("leak and shot-noise rates must be 0..",
                                                   kMaxRateHz, " Hz per pixel, the leak jitter 0..",
                                                   kMaxSigma));
  }
  return absl::OkStatus();
}

absl::StatusOr<ContrastEventModel> ContrastEventModel::Create(int width, int height,
                                                              const ContrastModelOptions& options) {
  RETURN_IF_ERROR(ValidateContrastModelOptions(options));
  if (width < 1 || height < 1 || width > 65535 || height > 65535) {
    return absl::InvalidArgumentError("the sensor must be 1..65535 pixels on each side");
  }
  ContrastEventModel model;
  model.width_ = width;
  model.height_ = height;
  model.options_ = options;
  model.rng_.seed(options.seed);
  const size_t pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
  model.log_.resize(pixels);
  model.reference_.resize(pixels);
  model.c_on_.resize(pixels);
  model.c_off_.resize(pixels);
  model.leak_.resize(pixels);
  model.last_event_.assign(pixels, kNoEvent);
  model.intensity_.resize(pixels);
  model.next_on_.resize(pixels);
  model.next_off_.resize(pixels);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (size_t p = 0; p < pixels; ++p) {
    model.c_on_[p] = static_cast<float>(
        std::max(kMinThreshold, options.threshold_on + options.threshold_sigma * unit(model.rng_)));
    model.c_off_[p] = static_cast<float>(std::max(
        kMinThreshold, options.threshold_off + options.threshold_sigma * unit(model.rng_)));
    const double factor = std::max(0.0, 1.0 + options.leak_jitter * unit(model.rng_));
    model.leak_[p] = static_cast<float>(options.leak_rate_hz * factor * model.c_on_[p] * 1e-6);
  }
  for (size_t p = 0; p < pixels; ++p) {
    model.next_on_[p] = static_cast<float>(model.Crossing(model.c_on_[p]));
    model.next_off_[p] = static_cast<float>(model.Crossing(model.c_off_[p]));
  }
  return model;
}

double ContrastEventModel::Crossing(double nominal) {
  if (options_.threshold_crossing_sigma == 0) return nominal;
  std::normal_distribution<double> jitter(0.0, options_.threshold_crossing_sigma);
  return std::max(kMinThreshold, nominal + jitter(rng_));
}

absl::Status ContrastEventModel::AddFrame(std::span<const float> intensity, int64_t t_us,
                                          std::vector<events::CdEvent>& out) {
  if (intensity.size() != log_.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("a frame of ", intensity.size(), " pixels for a sensor of ", log_.size()));
  }
  if (!started_) {
    for (size_t p = 0; p < log_.size(); ++p) {
      intensity_[p] = intensity[p];
      log_[p] = static_cast<float>(LinLog(intensity[p]));
      reference_[p] = log_[p];
    }
    started_ = true;
    last_t_ = t_us;
    ++stats_.frames;
    return absl::OkStatus();
  }
  if (t_us <= last_t_) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame time ", t_us, " us does not follow ", last_t_, " us"));
  }
  const int64_t t0 = last_t_;
  const double dt = static_cast<double>(t_us - t0);
  const float dt_f = static_cast<float>(dt);
  const size_t first = out.size();
  for (size_t p = 0; p < log_.size(); ++p) {
    const float L0 = log_[p];
    float L1 = L0;
    if (intensity[p] != intensity_[p]) {  // most pixels see the same value as before
      intensity_[p] = intensity[p];
      L1 = static_cast<float>(LinLog(intensity[p]));
      log_[p] = L1;
    }
    const float ref = reference_[p] - leak_[p] * dt_f;
    reference_[p] = ref;
    if (L1 < ref + next_on_[p] && L1 > ref - next_off_[p]) continue;  // no crossing
    EmitCrossings(p, L0, L1, t0, t_us, out);
  }
  AddShotNoise(t0, t_us, out);
  std::sort(out.begin() + static_cast<std::ptrdiff_t>(first), out.end(),
            [](const events::CdEvent& a, const events::CdEvent& b) {
              if (a.t_us != b.t_us) return a.t_us < b.t_us;
              if (a.y != b.y) return a.y < b.y;
              return a.x < b.x;
            });
  last_t_ = t_us;
  ++stats_.frames;
  return absl::OkStatus();
}

void ContrastEventModel::EmitCrossings(size_t p, double L0, double L1, int64_t t0, int64_t t1,
                                       std::vector<events::CdEvent>& out) {
  const double dt = static_cast<double>(t1 - t0);
  const double slope = L1 - L0;
  double ref = reference_[p];
  const bool on = L1 > ref;
  float& threshold = on ? next_on_[p] : next_off_[p];
  const float nominal = on ? c_on_[p] : c_off_[p];
  for (;;) {
    const double level = on ? ref + threshold : ref - threshold;
    if (on ? L1 < level : L1 > level) break;
    // When L passed the level in this interval, the interpolated time; when the reference
    // had already fallen behind (leak, a held crossing), the interval's start.
    const double f = slope != 0 ? std::clamp((level - L0) / slope, 0.0, 1.0) : 0.0;
    double t = static_cast<double>(t0) + f * dt;
    const int64_t ready = last_event_[p] + options_.refractory_us;
    if (t < static_cast<double>(ready)) {
      t = static_cast<double>(ready);
      ++stats_.refractory_held;
    }
    if (t > static_cast<double>(t1)) break;  // waits for a later frame
    const int64_t event_t = std::clamp<int64_t>(std::llround(t), t0, t1);
    out.push_back({event_t, static_cast<uint16_t>(p % static_cast<size_t>(width_)),
                   static_cast<uint16_t>(p / static_cast<size_t>(width_)),
                   static_cast<uint8_t>(on ? 1 : 0)});
    ++(on ? stats_.on_events : stats_.off_events);
    ref = level;
    last_event_[p] = event_t;
    threshold = static_cast<float>(Crossing(nominal));
  }
  reference_[p] = static_cast<float>(ref);
}

void ContrastEventModel::AddShotNoise(int64_t t0, int64_t t1, std::vector<events::CdEvent>& out) {
  if (options_.shot_noise_rate_hz == 0) return;
  const double expected = options_.shot_noise_rate_hz * static_cast<double>(log_.size()) *
                          static_cast<double>(t1 - t0) * 1e-6;
  std::poisson_distribution<int64_t> count(expected);
  std::uniform_int_distribution<size_t> pixel(0, log_.size() - 1);
  std::uniform_int_distribution<int64_t> time(t0 + 1, t1);
  std::bernoulli_distribution on(0.5);
  for (int64_t n = count(rng_); n > 0; --n) {
    const size_t p = pixel(rng_);
    const bool is_on = on(rng_);
    const int64_t t = time(rng_);
    out.push_back({t, static_cast<uint16_t>(p % static_cast<size_t>(width_)),
                   static_cast<uint16_t>(p / static_cast<size_t>(width_)),
                   static_cast<uint8_t>(is_on ? 1 : 0)});
    ++(is_on ? stats_.on_events : stats_.off_events);
    ++stats_.noise_events;
  }
}

}  // namespace neuropose::sim
