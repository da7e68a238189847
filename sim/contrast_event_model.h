// Intensity frames to DVS events with a contrast-threshold pixel model, in the manner of ESIM
// (Rebecq et al., CoRL 2018) and v2e (Hu et al., CVPRW 2021).
//
// Each pixel compares its log intensity L with a remembered reference L_ref. Between two
// frames L moves linearly in time; every time it crosses L_ref + C_on (L_ref - C_off) the pixel
// emits an ON (OFF) event at the interpolated crossing time and moves L_ref by that threshold.
// Non-idealities, each off at 0:
//   threshold mismatch  per pixel, C ~ N(C_nominal, sigma²), clamped to >= 0.01 (v2e's floor),
//                       fixed for the run; optionally also per crossing (ESIM: each
//                       crossing's threshold drawn anew after the previous event).
//   refractory period   after an event a pixel is blind for refractory_us: a crossing in that
//                       time fires when the period ends, if the frame interval still lasts,
//                       else it waits (the reference stays, as in v2e).
//   leak                the reference drifts down by leak_rate_hz · C_on per second (per-pixel
//                       rate jitter), so a static pixel fires ON at about leak_rate_hz.
//   shot noise          Poisson events at shot_noise_rate_hz per pixel, random polarity; the
//                       reference stays (so the rate is exactly the one asked for, with no
//                       recovery events).
// Log intensity uses a lin-log curve (v2e): ln(I) above kLinLogKnee, continued linearly
// below it, so black (I = 0) is finite. The photoreceptor's low-pass filter is not modelled.
//
// Defaults are v2e's EventEmulator defaults (v2ecore/emulator.py: thresholds 0.2/0.2, sigma
// 0.03, leak 0.1 Hz, no shot noise, no refractory period); Noisy() is its "noisy" preset
// (sigma 0.05, leak 0.1 Hz, shot noise 5 Hz, refractory 10 ms).
#pragma once

#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "events/event.h"

namespace neuropose::sim {

// Intensities are in [0, 1]; ln(20/255) is where v2e's lin-log turns linear (20 of 255 DN).
inline constexpr double kLinLogKnee = 20.0 / 255.0;
double LinLog(double intensity);

struct ContrastModelOptions {
  double threshold_on = 0.2;              // C_on, log-intensity units
  double threshold_off = 0.2;             // C_off
  double threshold_sigma = 0.03;          // per-pixel mismatch (standard deviation)
  double threshold_crossing_sigma = 0.0;  // per-crossing jitter (ESIM), standard deviation
  int64_t refractory_us = 0;
  double leak_rate_hz = 0.1;
  double leak_jitter = 0.1;  // per-pixel leak rate factor ~ N(1, jitter²), clamped >= 0
  double shot_noise_rate_hz = 0.0;
  uint64_t seed = 1;

  static ContrastModelOptions Noisy();
};

// OK, or INVALID_ARGUMENT naming the option.
absl::Status ValidateContrastModelOptions(const ContrastModelOptions& options);

struct ContrastModelStats {
  int64_t frames = 0;
  int64_t on_events = 0;
  int64_t off_events = 0;
  int64_t noise_events = 0;     // shot noise, included in on/off
  int64_t refractory_held = 0;  // crossings delayed by the refractory period
};

class ContrastEventModel {
 public:
  static absl::StatusOr<ContrastEventModel> Create(int width, int height,
                                                   const ContrastModelOptions& options);

  // The next intensity frame (height × width, row-major, [0, 1]) at t_us. The first frame
  // sets the references and gives no events; each later one appends the events of the
  // interval (previous frame, t_us] to `out`, sorted by time (ties by pixel, row-major).
  // INVALID_ARGUMENT when t_us does not increase or the frame has the wrong size.
  absl::Status AddFrame(std::span<const float> intensity, int64_t t_us,
                        std::vector<events::CdEvent>& out);

  const ContrastModelStats& stats() const { return stats_; }

 private:
  ContrastEventModel() = default;
  // The threshold of a pixel's next crossing: its own, jittered per crossing when asked.
  double Crossing(double nominal);
  // Emits the crossings of pixel p as L goes from L0 (t0) to L1 (t1), moving its reference.
  void EmitCrossings(size_t p, double L0, double L1, int64_t t0, int64_t t1,
                     std::vector<events::CdEvent>& out);
  void AddShotNoise(int64_t t0, int64_t t1, std::vector<events::CdEvent>& out);

  int width_ = 0;
  int height_ = 0;
  ContrastModelOptions options_;
  std::mt19937_64 rng_;
  bool started_ = false;
  int64_t last_t_ = 0;
  std::vector<float> intensity_;           // the last frame, to skip unchanged pixels
  std::vector<float> log_;                 // L at the last frame
  std::vector<float> reference_;           // L_ref
  std::vector<float> c_on_, c_off_;        // per-pixel thresholds (mismatch)
  std::vector<float> next_on_, next_off_;  // the next crossing's (c_on_/c_off_ + jitter)
  std::vector<float> leak_;                // per-pixel leak, log units per µs
  std::vector<int64_t> last_event_;        // per pixel, INT64_MIN / 2 before any
  ContrastModelStats stats_;
};

}  // namespace neuropose::sim
