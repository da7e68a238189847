#include "eval/loihi_experiment.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <random>
#include <set>
#include <tuple>
#include <utility>

#include <Eigen/Eigenvalues>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "backends/loihi2/energy_model.h"
#include "base/status_macros.h"
#include "eval/seeds.h"
#include "geometry/camera.h"
#include "geometry/metrics.h"

namespace neuropose::eval {
namespace {

// Streams of the seed derivation, so instance and solver seeds never coincide. The same
// hashing as pnp_experiment.cc (eval/seeds.h), with streams of its own.
constexpr uint64_t kInstanceStream = 11;
constexpr uint64_t kSolverStream = 12;

uint64_t DeriveSeed(uint64_t seed, uint64_t stream, int instance, int trial) {
  return HashSeed(seed, {stream, static_cast<uint64_t>(instance), static_cast<uint64_t>(trial)});
}

// Our own uniforms (not <random>'s distributions), so instances are the same on every
// standard library.
double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
}

// Uniform in {lo..hi}; the modulo bias is below 2^-50 for these ranges.
int UniformInt(std::mt19937_64& rng, int lo, int hi) {
  return lo + static_cast<int>(rng() % static_cast<uint64_t>(hi - lo + 1));
}

double Gaussian(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform(rng, 0, 1);
  const double u2 = Uniform(rng, 0, 1);
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
}

// Smallest standard deviation of the points along any direction.
double SmallestPrincipalStd(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) covariance += (p - mean) * (p - mean).transpose();
  covariance /= static_cast<double>(points.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance, Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(0.0, solver.eigenvalues()(0)));
}

std::vector<Eigen::Vector3d> IntegerPoints(const IntegerInstanceSetting& s, std::mt19937_64& rng) {
  while (true) {
    std::set<std::tuple<int, int, int>> seen;
    std::vector<Eigen::Vector3d> points;
    while (static_cast<int>(points.size()) < s.correspondences) {
      const int x = UniformInt(rng, -s.half_side, s.half_side);
      const int y = UniformInt(rng, -s.half_side, s.half_side);
      const int z = UniformInt(rng, -s.half_side, s.half_side);
      if (seen.insert({x, y, z}).second) points.emplace_back(x, y, z);
    }
    if (SmallestPrincipalStd(points) >= s.half_side / 4.0) return points;
  }
}

bool InImage(const IntegerInstanceSetting& s, const Eigen::Vector2d& pixel) {
  return pixel.x() >= 0 && pixel.x() <= s.width - 1 && pixel.y() >= 0 && pixel.y() <= s.height - 1;
}

// An integer offset of length in [min, max] px in a uniformly random direction.
Eigen::Vector2d OutlierOffset(const IntegerInstanceSetting& s, std::mt19937_64& rng) {
  while (true) {
    const double m = Uniform(rng, s.outlier_min_px, s.outlier_max_px);
    const double phi = Uniform(rng, 0, 2 * M_PI);
    const Eigen::Vector2d d(std::round(m * std::cos(phi)), std::round(m * std::sin(phi)));
    if (d.norm() >= s.outlier_min_px && d.norm() <= s.outlier_max_px) return d;
  }
}

LoihiSolveRecord SolveOne(const backends::PoseBackend& backend, const PnPInstance& instance,
                          uint64_t seed, backends::CpuEnergyMeter& meter,
                          std::string* energy_source) {
  LoihiSolveRecord record;
  absl::StatusOr<backends::SolveResult> result;
  meter.Restart();
  const backends::Stopwatch stopwatch;
  try {
    result = backend.Solve(instance.problem, seed);
  } catch (const std::exception& e) {
    // Backends should not throw; if one does, it is a failed solve, not a dead experiment.
    result = absl::InternalError(absl::StrCat("exception: ", e.what()));
  }
  record.wall_s = stopwatch.ElapsedMs() * 1e-3;
  record.host_cpu_s = meter.CpuSeconds();
  const cost::Energy energy = meter.Read();
  record.host_energy_j = energy.joules;
  *energy_source = cost::SourceAndDetail(energy);
  if (!result.ok()) {
    record.error = result.status().ToString();
    record.auc = 0.5;
    record.rotation_error_deg = 180.0;
    record.translation_error = instance.truth.t.norm();
    return record;
  }
  record.ok = true;
  record.auc = geometry::InlierOutlierAuc(
      geometry::ReprojectionErrorsPx(instance.problem, result->pose), instance.is_outlier);
  record.rotation_error_deg = geometry::RotationErrorDeg(result->pose.R, instance.truth.R);
  record.translation_error = geometry::TranslationError(result->pose.t, instance.truth.t);
  record.chip = result->chip;
  return record;
}

// "modeled" or "measured", the kind a source string starts with.
std::string SourceKind(const std::string& source) {
  return source.rfind("measured", 0) == 0 ? "measured" : "modeled";
}

// Says where the runtime, power and energy figures come from: the chip model, or the wall clock
// and the host meter.
void LabelCostSources(LoihiMethodResult& result) {
  if (result.on_chip) {
    const std::string model =
        absl::StrCat("modeled: chip energy and latency model, profile ", result.profile);
    result.runtime_s = {result.runtime_s.value, "modeled",
                        absl::StrCat(model, " (chip time per solve)")};
    result.power_w = {result.power_w.value, "modeled",
                      absl::StrCat(model, " (dynamic power, static excluded)")};
    result.energy_j = {result.energy_j.value, "modeled",
                       absl::StrCat(model, " (dynamic energy per solve)")};
  } else {
    result.runtime_s = {result.runtime_s.value, "measured",
                        "measured: wall clock (steady_clock) around Solve, one thread"};
    const std::string kind = SourceKind(result.host_energy_source);
    result.energy_j = {result.energy_j.value, kind, result.host_energy_source};
    result.power_w = {result.power_w.value, kind,
                      absl::StrCat(result.host_energy_source,
                                   "; power = that energy over the measured wall time")};
  }
}

// Aggregates one method's records (instance-major) into its result.
void SummarizeMethod(const LoihiExperimentConfig& config, LoihiMethodResult& result) {
  const int trials = config.trials;
  const int instances = config.instances;
  for (const LoihiSolveRecord& r : result.records) {
    if (r.ok && r.chip.has_value()) {
      result.on_chip = true;
      result.profile = r.chip->profile;
      break;
    }
  }
  std::vector<double> auc, rotation, translation, runtime, power, energy, host_wall;
  std::vector<double> all_rotations;
  int below_1deg = 0, chip_solves = 0;
  for (int t = 0; t < trials; ++t) {
    double sum_auc = 0, sum_rotation = 0, sum_translation = 0, sum_wall = 0;
    double sum_time = 0, sum_energy = 0;
    int costed = 0;
    for (int i = 0; i < instances; ++i) {
      const LoihiSolveRecord& r = result.records[static_cast<size_t>(i * trials + t)];
      sum_auc += r.auc;
      sum_rotation += r.rotation_error_deg;
      sum_translation += r.translation_error;
      sum_wall += r.wall_s;
      all_rotations.push_back(r.rotation_error_deg);
      if (r.rotation_error_deg < 1.0) ++below_1deg;
      ++result.solves;
      if (!r.ok) {
        if (result.failures == 0) result.first_failure = r.error;
        ++result.failures;
        continue;  // no cost figures: a failed chip solve has none
      }
      ++costed;
      if (result.on_chip && r.chip.has_value()) {
        sum_time += r.chip->chip_time_s;
        sum_energy += r.chip->dynamic_energy_j;
        ++chip_solves;
        result.mean_cores += r.chip->cores;
        result.mean_lanes += r.chip->lanes;
        result.mean_time_steps += static_cast<double>(r.chip->time_steps);
        result.mean_static_energy_j += r.chip->static_energy_j;
        result.saturations += r.chip->saturations;
        result.wraps += r.chip->wraps;
        result.weight_clips += r.chip->weight_clips;
      } else {
        sum_time += r.wall_s;
        sum_energy += r.host_energy_j;
      }
    }
    const double n = instances;
    auc.push_back(sum_auc / n);
    rotation.push_back(sum_rotation / n);
    translation.push_back(sum_translation / n);
    host_wall.push_back(sum_wall / n);
    if (costed > 0) {
      runtime.push_back(sum_time / costed);
      energy.push_back(sum_energy / costed);
      // Energy over time of the whole trial rather than a mean of per-solve ratios: a solve
      // shorter than the meter's resolution would otherwise weigh like any other.
      power.push_back(sum_time > 0 ? sum_energy / sum_time : 0.0);
    }
  }
  if (chip_solves > 0) {
    result.mean_cores /= chip_solves;
    result.mean_lanes /= chip_solves;
    result.mean_time_steps /= chip_solves;
    result.mean_static_energy_j /= chip_solves;
  }
  result.auc = Summarize(auc);
  result.rotation_error_deg = Summarize(rotation);
  result.translation_error = Summarize(translation);
  result.host_wall_s = Summarize(host_wall);
  result.median_rotation_error_deg = Median(std::move(all_rotations));
  result.fraction_rotation_below_1deg =
      result.solves > 0 ? static_cast<double>(below_1deg) / result.solves : 0.0;
  result.runtime_s.value = Summarize(runtime);
  result.power_w.value = Summarize(power);
  result.energy_j.value = Summarize(energy);
  LabelCostSources(result);
}

}  // namespace

absl::Status ValidateIntegerSetting(const IntegerInstanceSetting& s) {
  const auto bad = [](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat("integer instance setting: ", what));
  };
  if (s.correspondences < 6) return bad("correspondences must be >= 6");
  if (s.half_side < 1) return bad("half_side must be >= 1");
  const int lattice = 2 * s.half_side + 1;
  if (static_cast<int64_t>(lattice) * lattice * lattice < 4LL * s.correspondences) {
    return bad("the cube has too few integer points for the correspondences");
  }
  if (s.focal_px < 1 || s.width < 2 || s.height < 2 || s.cx < 0 || s.cx >= s.width || s.cy < 0 ||
      s.cy >= s.height) {
    return bad("the camera needs focal_px >= 1 and its principal point inside the image");
  }
  if (s.max_lateral < 0 || s.min_depth > s.max_depth) {
    return bad("max_lateral must be >= 0 and min_depth <= max_depth");
  }
  // Every point in front of the camera, by a margin, whatever the rotation.
  if (s.min_depth <= 2 * s.half_side) return bad("min_depth must exceed 2 * half_side");
  // The pose redraw loop ends (almost surely) when some pose it can draw sees every point with
  // room to spare: the unrotated, centred one at max_depth, whose farthest image point is a
  // cube corner at depth max_depth - half_side.
  const double spread = static_cast<double>(s.focal_px) * s.half_side / (s.max_depth - s.half_side);
  if (spread + 1 >= std::min({s.cx, s.cy, s.width - 1 - s.cx, s.height - 1 - s.cy})) {
    return bad("the cube does not fit the image at max_depth: lower focal_px or raise the depth");
  }
  if (!(s.max_rotation_deg >= 0 && s.max_rotation_deg <= 180)) {
    return bad("max_rotation_deg must be in [0, 180]");
  }
  if (s.min_outliers < 0 || s.min_outliers > s.max_outliers ||
      s.correspondences - s.max_outliers < 6) {
    return bad("outliers must satisfy 0 <= min_outliers <= max_outliers <= correspondences - 6");
  }
  if (s.outlier_min_px < 1 || s.outlier_min_px > s.outlier_max_px) {
    return bad("outlier offsets must satisfy 1 <= outlier_min_px <= outlier_max_px");
  }
  if (!(s.threshold_px > 0)) return bad("threshold_px must be positive");
  return absl::OkStatus();
}

PnPInstance MakeIntegerInstance(const LoihiExperimentConfig& config, int index) {
  const IntegerInstanceSetting& s = config.setting;
  std::mt19937_64 rng(DeriveSeed(config.seed, kInstanceStream, index, 0));
  PnPInstance out;
  geometry::PnPProblem& problem = out.problem;
  problem.id = absl::StrCat("integer/", index);
  problem.threshold_px = s.threshold_px;
  problem.camera.K << s.focal_px, 0, s.cx, 0, s.focal_px, s.cy, 0, 0, 1;
  problem.points3d = IntegerPoints(s, rng);

  std::vector<Eigen::Vector2d> exact;
  while (true) {
    const Eigen::Vector3d axis =
        Eigen::Vector3d(Gaussian(rng), Gaussian(rng), Gaussian(rng)).normalized();
    const double angle = Uniform(rng, 0, s.max_rotation_deg) * M_PI / 180;
    out.truth.R = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    out.truth.t = Eigen::Vector3d(UniformInt(rng, -s.max_lateral, s.max_lateral),
                                  UniformInt(rng, -s.max_lateral, s.max_lateral),
                                  UniformInt(rng, s.min_depth, s.max_depth));
    exact = geometry::ProjectToPixels(problem.camera, out.truth, problem.points3d);
    if (std::all_of(exact.begin(), exact.end(),
                    [&](const Eigen::Vector2d& p) { return InImage(s, p.array().round()); })) {
      break;
    }
  }
  problem.points2d.clear();
  for (const Eigen::Vector2d& p : exact) problem.points2d.push_back(p.array().round().matrix());

  const int n = s.correspondences;
  const int outliers = UniformInt(rng, s.min_outliers, s.max_outliers);
  std::vector<int> order(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) order[static_cast<size_t>(i)] = i;
  // Fisher-Yates with our own integers, for the same reason as Uniform.
  for (int i = n - 1; i > 0; --i)
    std::swap(order[static_cast<size_t>(i)], order[static_cast<size_t>(UniformInt(rng, 0, i))]);
  out.is_outlier.assign(static_cast<size_t>(n), false);
  for (int k = 0; k < outliers; ++k) {
    const size_t i = static_cast<size_t>(order[static_cast<size_t>(k)]);
    out.is_outlier[i] = true;
    problem.points2d[i] += OutlierOffset(s, rng);
  }
  return out;
}

uint64_t LoihiSolverSeed(const LoihiExperimentConfig& config, int instance, int trial) {
  return DeriveSeed(config.seed, kSolverStream, instance, trial);
}

absl::StatusOr<LoihiReport> RunLoihiExperiment(const std::vector<Method>& methods,
                                               const LoihiExperimentConfig& config) {
  if (methods.empty()) return absl::InvalidArgumentError("no methods");
  std::set<std::string> labels;
  for (const Method& method : methods) {
    if (method.backend == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("method '", method.label, "' has no backend"));
    }
    if (!labels.insert(method.label).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("duplicate method label '", method.label, "'"));
    }
  }
  if (config.instances < 1 || config.trials < 1) {
    return absl::InvalidArgumentError(absl::StrCat("instances and trials must be >= 1, got ",
                                                   config.instances, " and ", config.trials));
  }
  RETURN_IF_ERROR(ValidateIntegerSetting(config.setting));

  LoihiReport report;
  report.setting = config.setting;
  report.instances = config.instances;
  report.trials = config.trials;
  report.seed = config.seed;
  report.methods.resize(methods.size());
  for (size_t m = 0; m < methods.size(); ++m) {
    report.methods[m].method = methods[m].label;
    report.methods[m].backend = std::string(methods[m].backend->name());
    report.methods[m].records.reserve(static_cast<size_t>(config.instances * config.trials));
  }
  backends::CpuEnergyMeter meter(backends::loihi2::HostCpuPowerOf(), config.powercap_root);
  const int64_t total = static_cast<int64_t>(config.instances) * config.trials;
  int64_t done = 0;
  for (int i = 0; i < config.instances; ++i) {
    const PnPInstance instance = MakeIntegerInstance(config, i);
    IntegerInstanceSummary summary;
    summary.outliers =
        static_cast<int>(std::count(instance.is_outlier.begin(), instance.is_outlier.end(), true));
    summary.rotation_deg = Eigen::AngleAxisd(instance.truth.R).angle() * 180 / M_PI;
    summary.translation = instance.truth.t;
    report.instance_summaries.push_back(summary);
    for (int t = 0; t < config.trials; ++t) {
      const uint64_t seed = LoihiSolverSeed(config, i, t);
      for (size_t m = 0; m < methods.size(); ++m) {
        LoihiMethodResult& result = report.methods[m];
        LoihiSolveRecord record =
            SolveOne(*methods[m].backend, instance, seed, meter, &result.host_energy_source);
        record.instance = i;
        record.trial = t;
        result.records.push_back(std::move(record));
      }
      if (config.progress) config.progress(++done, total);
    }
  }
  for (LoihiMethodResult& result : report.methods) SummarizeMethod(config, result);
  return report;
}

}  // namespace neuropose::eval
