// The paper's Loihi 2 experiment (eval loihi): the integer instances, determinism, a sanity
// level for the OpenCV baseline, the modeled/measured labels of the report, the PNG, and the CLI
// as a real process.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "absl/status/status.h"
#include "backends/registry.h"
#include "eval/loihi_experiment.h"
#include "eval/loihi_report.h"
#include "geometry/camera.h"
#include "tests/run_command.h"

namespace neuropose::eval {
namespace {

bool IsInteger(double v) { return std::isfinite(v) && v == std::round(v); }

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(testing::TempDir()) / (std::to_string(getpid()) + "_" + name))
      .string();
}

// Cheap NeuroPnP for both network backends: far from the paper's K/G/L, enough to exercise the
// networks, the chip model and the meters.
backends::BackendConfig CheapConfig() {
  backends::BackendConfig config;
  for (neuropnp::NeuroPnPOptions* o : {&config.neuropnp, &config.loihi2}) {
    o->hypotheses = 8;
    o->inverse_iterations = 3;
    o->gradient_steps = 30;
  }
  return config;
}

struct Methods {
  std::vector<std::unique_ptr<backends::PoseBackend>> owned;
  std::vector<Method> methods;
};

Methods MakeMethods(const std::vector<std::string>& names) {
  Methods out;
  for (const std::string& name : names) {
    auto backend = backends::MakeBackend(name, CheapConfig());
    EXPECT_TRUE(backend.ok()) << backend.status();
    if (!backend.ok()) continue;
    out.owned.push_back(*std::move(backend));
    out.methods.push_back({name, out.owned.back().get()});
  }
  return out;
}

LoihiExperimentConfig SmallConfig(int instances, int trials) {
  LoihiExperimentConfig config;
  config.instances = instances;
  config.trials = trials;
  config.seed = 5;
  return config;
}

TEST(IntegerInstances, AreIntegerWithThreeToSixOutliersAndAnAlmostIntegralPose) {
  const LoihiExperimentConfig config = SmallConfig(20, 1);
  ASSERT_TRUE(ValidateIntegerSetting(config.setting).ok());
  for (int i = 0; i < config.instances; ++i) {
    SCOPED_TRACE(i);
    const PnPInstance instance = MakeIntegerInstance(config, i);
    const geometry::PnPProblem& problem = instance.problem;
    ASSERT_EQ(problem.points3d.size(), 15u);
    ASSERT_EQ(problem.points2d.size(), 15u);
    EXPECT_EQ(problem.threshold_px, 1.0);
    EXPECT_TRUE(problem.camera.distortion.empty());
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) EXPECT_TRUE(IsInteger(problem.camera.K(r, c)));
    }
    for (const Eigen::Vector3d& X : problem.points3d) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_TRUE(IsInteger(X(k)));
        EXPECT_LE(std::abs(X(k)), 10.0);
      }
    }
    for (const Eigen::Vector2d& x : problem.points2d) {
      EXPECT_TRUE(IsInteger(x.x()) && IsInteger(x.y())) << x.transpose();
    }
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(IsInteger(instance.truth.t(k)));
    EXPECT_LE(Eigen::AngleAxisd(instance.truth.R).angle() * 180 / M_PI, 10.0 + 1e-9);

    const int outliers =
        static_cast<int>(std::count(instance.is_outlier.begin(), instance.is_outlier.end(), true));
    EXPECT_GE(outliers, 3);
    EXPECT_LE(outliers, 6);
    // Inliers are rounded projections (within 1 px), outliers displaced by 3-10 px.
    const std::vector<Eigen::Vector2d> exact =
        geometry::ProjectToPixels(problem.camera, instance.truth, problem.points3d);
    for (size_t k = 0; k < exact.size(); ++k) {
      const double error = (problem.points2d[k] - exact[k]).norm();
      if (instance.is_outlier[k]) {
        EXPECT_GE(error, 3.0 - std::sqrt(0.5));
        EXPECT_LE(error, 10.0 + std::sqrt(0.5));
      } else {
        EXPECT_LE(error, std::sqrt(0.5) + 1e-9);
      }
    }
  }
}

TEST(IntegerInstances, DependOnTheSeedAndIndexOnly) {
  const LoihiExperimentConfig config = SmallConfig(3, 1);
  LoihiExperimentConfig other = config;
  other.seed = config.seed + 1;
  for (int i = 0; i < 3; ++i) {
    const PnPInstance a = MakeIntegerInstance(config, i);
    const PnPInstance b = MakeIntegerInstance(config, i);
    EXPECT_EQ(a.problem.points2d, b.problem.points2d);
    EXPECT_EQ(a.problem.points3d, b.problem.points3d);
    EXPECT_EQ(a.is_outlier, b.is_outlier);
    EXPECT_NE(a.problem.points3d, MakeIntegerInstance(other, i).problem.points3d);
  }
  EXPECT_NE(MakeIntegerInstance(config, 0).problem.points3d,
            MakeIntegerInstance(config, 1).problem.points3d);
  EXPECT_NE(LoihiSolverSeed(config, 0, 0), LoihiSolverSeed(config, 0, 1));
}

TEST(IntegerInstances, BadSettingsAreRejected) {
  IntegerInstanceSetting setting;
  setting.max_outliers = 10;  // leaves 5 inliers, fewer than a sample
  EXPECT_EQ(ValidateIntegerSetting(setting).code(), absl::StatusCode::kInvalidArgument);
  setting = IntegerInstanceSetting();
  setting.focal_px = 5000;  // the cube cannot fit the image
  EXPECT_EQ(ValidateIntegerSetting(setting).code(), absl::StatusCode::kInvalidArgument);
  setting = IntegerInstanceSetting();
  setting.min_depth = 15;  // points could be behind the camera
  EXPECT_EQ(ValidateIntegerSetting(setting).code(), absl::StatusCode::kInvalidArgument);
}

TEST(LoihiExperiment, RejectsBadInputs) {
  Methods m = MakeMethods({"opencv-epnp"});
  EXPECT_EQ(RunLoihiExperiment({}, SmallConfig(1, 1)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RunLoihiExperiment({m.methods[0], m.methods[0]}, SmallConfig(1, 1)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RunLoihiExperiment(m.methods, SmallConfig(1, 0)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RunLoihiExperiment({{"null", nullptr}}, SmallConfig(1, 1)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(LoihiExperiment, OpenCvEpnpSeparatesTheOutliers) {
  Methods m = MakeMethods({"opencv-epnp"});
  const absl::StatusOr<LoihiReport> report = RunLoihiExperiment(m.methods, SmallConfig(20, 2));
  ASSERT_TRUE(report.ok()) << report.status();
  const LoihiMethodResult& r = report->methods.at(0);
  EXPECT_EQ(r.solves, 40);
  EXPECT_EQ(r.failures, 0) << r.first_failure;
  EXPECT_GT(r.auc.mean, 0.9);
  EXPECT_LT(r.median_rotation_error_deg, 2.0);
  EXPECT_FALSE(r.on_chip);
  EXPECT_EQ(r.runtime_s.kind, "measured");
  EXPECT_GT(r.runtime_s.value.mean, 0.0);
}

TEST(LoihiExperiment, SameSeedSameNumbers) {
  Methods m = MakeMethods({"loihi2", "cpu", "opencv-epnp"});
  const LoihiExperimentConfig config = SmallConfig(2, 2);
  const absl::StatusOr<LoihiReport> a = RunLoihiExperiment(m.methods, config);
  const absl::StatusOr<LoihiReport> b = RunLoihiExperiment(m.methods, config);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->methods.size(), 3u);
  for (size_t k = 0; k < a->methods.size(); ++k) {
    const LoihiMethodResult& x = a->methods[k];
    const LoihiMethodResult& y = b->methods[k];
    SCOPED_TRACE(x.method);
    EXPECT_EQ(x.auc.mean, y.auc.mean);
    EXPECT_EQ(x.auc.std, y.auc.std);
    EXPECT_EQ(x.rotation_error_deg.mean, y.rotation_error_deg.mean);
    EXPECT_EQ(x.translation_error.mean, y.translation_error.mean);
    EXPECT_EQ(x.failures, y.failures);
    ASSERT_EQ(x.records.size(), y.records.size());
    for (size_t s = 0; s < x.records.size(); ++s) {
      EXPECT_EQ(x.records[s].rotation_error_deg, y.records[s].rotation_error_deg);
      EXPECT_EQ(x.records[s].chip.has_value(), y.records[s].chip.has_value());
      if (x.records[s].chip && y.records[s].chip) {
        EXPECT_EQ(x.records[s].chip->chip_time_s, y.records[s].chip->chip_time_s);
        EXPECT_EQ(x.records[s].chip->dynamic_energy_j, y.records[s].chip->dynamic_energy_j);
      }
    }
    // The chip's figures are modeled, hence reproducible too; the host's are wall clock.
    if (x.on_chip) {
      EXPECT_EQ(x.runtime_s.value.mean, y.runtime_s.value.mean);
      EXPECT_EQ(x.power_w.value.mean, y.power_w.value.mean);
    }
  }
  // Different solver seeds in different trials: the network methods do not all agree.
  const LoihiMethodResult& loihi = a->methods[0];
  EXPECT_TRUE(loihi.on_chip);
  EXPECT_GT(loihi.runtime_s.value.mean, 0.0);
  EXPECT_GT(loihi.power_w.value.mean, 0.0);
}

class LoihiReportTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    methods_ = new Methods(MakeMethods({"loihi2", "cpu", "opencv-epnp"}));
    auto report = RunLoihiExperiment(methods_->methods, SmallConfig(2, 2));
    ASSERT_TRUE(report.ok()) << report.status();
    report_ = new LoihiReport(*std::move(report));
  }
  static void TearDownTestSuite() {
    delete report_;
    delete methods_;
  }
  static Methods* methods_;
  static LoihiReport* report_;
};
Methods* LoihiReportTest::methods_ = nullptr;
LoihiReport* LoihiReportTest::report_ = nullptr;

TEST_F(LoihiReportTest, JsonHasEveryMethodWithItsKinds) {
  ASSERT_NE(report_, nullptr);
  const nlohmann::json json = nlohmann::json::parse(LoihiReportToJson(*report_).dump());
  EXPECT_EQ(json["experiment"], "loihi");
  EXPECT_EQ(json["config"]["instances"], 2);
  EXPECT_EQ(json["config"]["trials"], 2);
  EXPECT_EQ(json["config"]["setting"]["correspondences"], 15);
  EXPECT_EQ(json["instances"].size(), 2u);
  ASSERT_EQ(json["methods"].size(), 3u);
  for (const auto& m : json["methods"]) {
    SCOPED_TRACE(m["method"].get<std::string>());
    for (const char* figure : {"runtime_s", "power_w", "energy_j"}) {
      const std::string kind = m[figure]["kind"];
      EXPECT_TRUE(kind == "modeled" || kind == "measured") << kind;
      // The source says its kind first, in full.
      EXPECT_EQ(m[figure]["source"].get<std::string>().rfind(kind, 0), 0u);
      EXPECT_GT(m[figure]["mean"].get<double>(), 0.0);
    }
    EXPECT_GE(m["auc"]["mean"].get<double>(), 0.0);
    EXPECT_EQ(m["solves"], 4);
  }
  const auto& loihi = json["methods"][0];
  EXPECT_EQ(loihi["method"], "loihi2");
  EXPECT_TRUE(loihi["on_chip"]);
  EXPECT_EQ(loihi["runtime_s"]["kind"], "modeled");
  EXPECT_EQ(loihi["power_w"]["kind"], "modeled");
  const std::string profile = loihi["profile"];
  EXPECT_FALSE(profile.empty());
  EXPECT_NE(loihi["power_w"]["source"].get<std::string>().find(profile), std::string::npos);
  EXPECT_GE(loihi["chip"]["cores"].get<double>(), 1.0);
  for (const size_t k : {1u, 2u}) {
    const auto& m = json["methods"][k];
    EXPECT_FALSE(m["on_chip"]);
    EXPECT_FALSE(m.contains("chip"));
    EXPECT_EQ(m["runtime_s"]["kind"], "measured");
    // The meter's source verbatim.
    EXPECT_EQ(m["energy_j"]["source"], m["host"]["energy_source"]);
  }
  EXPECT_EQ(json["methods"][1]["method"], "cpu");
  EXPECT_EQ(json["methods"][2]["method"], "opencv-epnp");

  const std::string table = FormatLoihiTable(*report_);
  for (const char* needle :
       {"loihi2", "cpu", "opencv-epnp", "modeled", "measured", profile.c_str()}) {
    EXPECT_NE(table.find(needle), std::string::npos) << needle << "\n" << table;
  }
}

TEST_F(LoihiReportTest, WritesThePngAndFailsCleanlyOnABadPath) {
  ASSERT_NE(report_, nullptr);
  const std::string path = TempPath("loihi.png");
  ASSERT_TRUE(WriteLoihiPlotPng(*report_, path).ok());
  std::ifstream file(path, std::ios::binary);
  char signature[8] = {};
  file.read(signature, 8);
  EXPECT_EQ(std::string(signature + 1, 3), "PNG");
  EXPECT_GT(std::filesystem::file_size(path), 10000u);
  std::filesystem::remove(path);

  const absl::Status bad = WriteLoihiPlotPng(*report_, "/nonexistent-dir/loihi.png");
  EXPECT_EQ(bad.code(), absl::StatusCode::kUnavailable) << bad;
  EXPECT_EQ(WriteLoihiPlotPng(LoihiReport(), path).code(), absl::StatusCode::kInvalidArgument);
}

// Readable RAPL counters make the CPU figures "measured", naming RAPL; this directory mimics
// /sys/class/powercap with one package zone (its counter does not move, so 0 J).
TEST(LoihiExperiment, ReadableRaplCountersAreLabelledMeasured) {
  const std::filesystem::path root = TempPath("powercap");
  std::filesystem::create_directories(root / "intel-rapl:0");
  std::ofstream(root / "intel-rapl:0" / "energy_uj") << "1000\n";
  std::ofstream(root / "intel-rapl:0" / "max_energy_range_uj") << "262143328850\n";
  Methods m = MakeMethods({"opencv-epnp"});
  LoihiExperimentConfig config = SmallConfig(1, 1);
  config.powercap_root = root.string();
  const absl::StatusOr<LoihiReport> report = RunLoihiExperiment(m.methods, config);
  std::filesystem::remove_all(root);
  ASSERT_TRUE(report.ok()) << report.status();
  const LoihiMethodResult& r = report->methods.at(0);
  EXPECT_EQ(r.power_w.kind, "measured");
  EXPECT_EQ(r.energy_j.kind, "measured");
  EXPECT_NE(r.host_energy_source.find("RAPL"), std::string::npos) << r.host_energy_source;
}

// ---- The CLI, as a real process ----------------------------------------------------------

using CliRun = neuropose::test_support::CommandRun;

CliRun RunCli(const std::string& args) {
  const std::string command = std::string(NEUROPOSE_CLI) + " " + args + " < /dev/null 2>&1";
  return neuropose::test_support::RunCommand(command);
}

TEST(EvalLoihiCli, RunsEndToEnd) {
  const std::string json_path = TempPath("cli_loihi.json");
  const std::string png_path = TempPath("cli_loihi.png");
  const CliRun run = RunCli(
      "eval loihi --instances 2 --trials 1 --hypotheses 8 "
      "--inverse_iterations 3 --gradient_steps 30 --json " +
      json_path + " --plot " + png_path);
  ASSERT_EQ(run.exit_code, 0) << run.out;
  EXPECT_NE(run.out.find("eval loihi"), std::string::npos) << run.out;
  std::ifstream file(json_path);
  const nlohmann::json json = nlohmann::json::parse(file);
  const std::vector<std::string> expected = {"loihi2",      "loihi2-v2",  "cpu",         "cpu-v2",
                                             "opencv-epnp", "opencv-p3p", "opencv-usac", "opengv"};
  ASSERT_EQ(json["methods"].size(), expected.size());
  for (size_t m = 0; m < expected.size(); ++m) EXPECT_EQ(json["methods"][m]["method"], expected[m]);
  EXPECT_EQ(json["methods"][0]["power_w"]["kind"], "modeled");
  EXPECT_EQ(json["config"]["trials"], 1);
  EXPECT_GT(std::filesystem::file_size(png_path), 10000u);
  std::filesystem::remove(json_path);
  std::filesystem::remove(png_path);
}

TEST(EvalLoihiCli, RefusesThreadsAndBadPaths) {
  CliRun run = RunCli("eval loihi --instances 1 --trials 1 --threads 2");
  EXPECT_EQ(run.exit_code, 1) << run.out;
  EXPECT_NE(run.out.find("one thread"), std::string::npos) << run.out;
  run = RunCli(
      "eval loihi --instances 1 --trials 1 --methods opencv-epnp "
      "--plot /nonexistent-dir/x.png");
  EXPECT_EQ(run.exit_code, 1) << run.out;
  EXPECT_NE(run.out.find("cannot write /nonexistent-dir/x.png"), std::string::npos) << run.out;
  run = RunCli("eval loihi --trials 0");
  EXPECT_EQ(run.exit_code, 1) << run.out;
  run = RunCli("eval nonsense");
  EXPECT_EQ(run.exit_code, 1) << run.out;
  EXPECT_NE(run.out.find("eval loihi"), std::string::npos) << run.out;
}

}  // namespace
}  // namespace neuropose::eval
