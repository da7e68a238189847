// The validation experiment: determinism across thread counts, a sanity level for the OpenCV
// baseline, failure accounting, the FRESH loader, and the report writers.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "absl/status/status.h"
#include "backends/registry.h"
#include "eval/fresh_dataset.h"
#include "eval/instances.h"
#include "eval/pnp_experiment.h"
#include "eval/report.h"
#include "geometry/camera.h"
#include "tests/shared_data.h"

namespace neuropose::eval {
namespace {

std::unique_ptr<backends::PoseBackend> Backend(const std::string& name) {
  backends::BackendConfig config;
  // Cheap NeuroPnP: far from the paper's K/G/L, enough to exercise the network.
  config.neuropnp.inverse_iterations = 5;
  config.neuropnp.gradient_steps = 100;
  config.neuropnp.hypotheses = 20;
  absl::StatusOr<std::unique_ptr<backends::PoseBackend>> backend =
      backends::MakeBackend(name, config);
  EXPECT_TRUE(backend.ok()) << backend.status();
  return backend.ok() ? std::move(*backend) : nullptr;
}

ExperimentObject Satellite(int poses) {
  return {BuiltinScene("fresh-satellite", poses, /*seed=*/7), FreshSetting()};
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(testing::TempDir()) / name).string();
}

// Every number of a report except times, which are wall clock.
void ExpectSameNumbers(const ExperimentReport& a, const ExperimentReport& b) {
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (size_t r = 0; r < a.rows.size(); ++r) {
    const RowStats& x = a.rows[r].stats;
    const RowStats& y = b.rows[r].stats;
    SCOPED_TRACE(a.rows[r].method + " eta " + std::to_string(a.rows[r].outlier_ratio));
    EXPECT_EQ(a.rows[r].method, b.rows[r].method);
    EXPECT_EQ(a.rows[r].outlier_ratio, b.rows[r].outlier_ratio);
    EXPECT_EQ(x.auc.mean, y.auc.mean);
    EXPECT_EQ(x.auc.std, y.auc.std);
    EXPECT_EQ(x.rotation_error_deg.mean, y.rotation_error_deg.mean);
    EXPECT_EQ(x.rotation_error_deg.std, y.rotation_error_deg.std);
    EXPECT_EQ(x.translation_error.mean, y.translation_error.mean);
    EXPECT_EQ(x.translation_error.std, y.translation_error.std);
    EXPECT_EQ(x.relative_translation_error.mean, y.relative_translation_error.mean);
    EXPECT_EQ(x.median_rotation_error_deg, y.median_rotation_error_deg);
    EXPECT_EQ(x.fraction_rotation_below_1deg, y.fraction_rotation_below_1deg);
    EXPECT_EQ(x.failures, y.failures);
    EXPECT_EQ(x.solves, y.solves);
    ASSERT_EQ(x.per_run.size(), y.per_run.size());
    for (size_t k = 0; k < x.per_run.size(); ++k) {
      EXPECT_EQ(x.per_run[k].auc, y.per_run[k].auc);
      EXPECT_EQ(x.per_run[k].rotation_error_deg, y.per_run[k].rotation_error_deg);
      EXPECT_EQ(x.per_run[k].translation_error, y.per_run[k].translation_error);
    }
  }
}

TEST(ExperimentTest, SameNumbersWithOneOrTwoThreads) {
  const auto epnp = Backend("opencv-epnp");
  const auto cpu = Backend("cpu");
  ASSERT_NE(epnp, nullptr);
  ASSERT_NE(cpu, nullptr);
  const std::vector<Method> methods = {{"RobustPnP-EPnP", epnp.get()}, {"NeuroPnP", cpu.get()}};
  ExperimentConfig config;
  config.outlier_ratios = {0.1, 0.4};
  config.runs = 2;
  config.instances_per_object = 3;
  config.threads = 1;
  const absl::StatusOr<ExperimentReport> one = RunExperiment({Satellite(2)}, methods, config);
  ASSERT_TRUE(one.ok()) << one.status();
  config.threads = 2;
  const absl::StatusOr<ExperimentReport> two = RunExperiment({Satellite(2)}, methods, config);
  ASSERT_TRUE(two.ok()) << two.status();
  // Rows: object x method x eta, in input order.
  ASSERT_EQ(one->rows.size(), 4u);
  EXPECT_EQ(one->rows[0].method, "RobustPnP-EPnP");
  EXPECT_EQ(one->rows[1].outlier_ratio, 0.4);
  EXPECT_EQ(one->rows[2].method, "NeuroPnP");
  EXPECT_EQ(one->rows[2].backend, "cpu");
  EXPECT_EQ(one->rows[0].stats.solves, 6);
  EXPECT_EQ(one->rows[0].stats.per_run.size(), 2u);
  ExpectSameNumbers(*one, *two);
}

TEST(ExperimentTest, InstancesDependOnlyOnTheirIndices) {
  const ExperimentObject object = Satellite(2);
  ExperimentConfig config;
  const PnPInstance a = MakeExperimentInstance(object, 0, config, 2, 3, 4);
  const PnPInstance b = MakeExperimentInstance(object, 0, config, 2, 3, 4);
  const PnPInstance c = MakeExperimentInstance(object, 0, config, 2, 4, 4);
  ASSERT_EQ(a.problem.points2d.size(), 18u);
  int outliers = 0;
  for (size_t i = 0; i < a.problem.points2d.size(); ++i) {
    EXPECT_EQ(a.problem.points2d[i], b.problem.points2d[i]);
    outliers += a.is_outlier[i] ? 1 : 0;
  }
  EXPECT_EQ(outliers, 5);  // round(0.3 * 18)
  EXPECT_NE(a.problem.points2d[0], c.problem.points2d[0]);
  // Instance 4 of a 2-pose scene cycles to pose 0.
  EXPECT_EQ(a.truth.t, object.scene.poses[0].t);
}

// The brief's level "< 1 deg at eta 0.1" does not hold at FRESH's sigma = 3 px on the
// built-in satellite: it sits ~11 m away (weak perspective), so even outlier-free EPnP on all
// 18 points is off by ~2.1 deg there (0 at sigma = 0, linear in sigma). Hence two checks: the
// FRESH setting within 3 deg, and the same scene at sigma = 0.5 px within 1 deg (~0.4 seen).
ExperimentReport RunEpnpAtTenPercent(const NoiseSetting& setting) {
  const auto epnp = Backend("opencv-epnp");
  EXPECT_NE(epnp, nullptr);
  ExperimentConfig config;
  config.outlier_ratios = {0.1};
  config.runs = 2;
  config.instances_per_object = 20;
  ExperimentObject object = Satellite(20);
  object.setting = setting;
  absl::StatusOr<ExperimentReport> report =
      RunExperiment({object}, {{"RobustPnP-EPnP", epnp.get()}}, config);
  EXPECT_TRUE(report.ok()) << report.status();
  return report.ok() ? *std::move(report) : ExperimentReport{};
}

TEST(ExperimentTest, OpencvEpnpIsAccurateAtTenPercentOutliers) {
  const ExperimentReport fresh = RunEpnpAtTenPercent(FreshSetting());
  ASSERT_EQ(fresh.rows.size(), 1u);
  const RowStats& stats = fresh.rows[0].stats;
  EXPECT_EQ(stats.failures, 0) << stats.first_failure;
  EXPECT_GT(stats.auc.mean, 0.9);
  EXPECT_LT(stats.rotation_error_deg.mean, 3.0);
  EXPECT_LT(stats.relative_translation_error.mean, 0.05);
  EXPECT_GT(stats.mean_time_ms, 0.0);

  NoiseSetting low_noise = FreshSetting();
  low_noise.sigma_px = 0.5;
  const ExperimentReport low = RunEpnpAtTenPercent(low_noise);
  ASSERT_EQ(low.rows.size(), 1u);
  EXPECT_GT(low.rows[0].stats.auc.mean, 0.9);
  EXPECT_LT(low.rows[0].stats.rotation_error_deg.mean, 1.0);
  EXPECT_GT(low.rows[0].stats.fraction_rotation_below_1deg, 0.5);
}

// A backend that never finds a pose.
class FailingBackend final : public backends::PoseBackend {
 public:
  std::string_view name() const override { return "failing"; }
  absl::StatusOr<backends::SolveResult> Solve(const geometry::PnPProblem&,
                                              uint64_t) const override {
    return absl::NotFoundError("no pose");
  }
};

TEST(ExperimentTest, FailuresArePenalizedAndCounted) {
  const FailingBackend failing;
  ExperimentConfig config;
  config.outlier_ratios = {0.2};
  config.runs = 2;
  config.instances_per_object = 2;
  const ExperimentObject object = Satellite(2);
  const absl::StatusOr<ExperimentReport> report =
      RunExperiment({object}, {{"failing", &failing}}, config);
  ASSERT_TRUE(report.ok()) << report.status();
  const RowStats& stats = report->rows[0].stats;
  EXPECT_EQ(stats.failures, 4);
  EXPECT_EQ(stats.solves, 4);
  EXPECT_EQ(stats.rotation_error_deg.mean, 180.0);
  EXPECT_EQ(stats.rotation_error_deg.std, 0.0);
  EXPECT_EQ(stats.auc.mean, 0.5);
  EXPECT_EQ(stats.relative_translation_error.mean, 1.0);
  const double mean_norm = 0.5 * (object.scene.poses[0].t.norm() + object.scene.poses[1].t.norm());
  EXPECT_NEAR(stats.translation_error.mean, mean_norm, 1e-9 * mean_norm);
  EXPECT_EQ(stats.fraction_rotation_below_1deg, 0.0);
  EXPECT_NE(stats.first_failure.find("no pose"), std::string::npos);
  EXPECT_NE(FormatTable(*report).find("4/4"), std::string::npos);
}

TEST(ExperimentTest, RejectsMalformedInputs) {
  const auto epnp = Backend("opencv-epnp");
  ExperimentConfig config;
  EXPECT_EQ(RunExperiment({}, {{"a", epnp.get()}}, config).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RunExperiment({Satellite(1)}, {{"a", nullptr}}, config).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(
      RunExperiment({Satellite(1)}, {{"a", epnp.get()}, {"a", epnp.get()}}, config).status().code(),
      absl::StatusCode::kInvalidArgument);
  config.outlier_ratios = {1.0};
  EXPECT_EQ(RunExperiment({Satellite(1)}, {{"a", epnp.get()}}, config).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(FreshDatasetTest, LoadsRealFileWithExactKeypoints) {
  const std::string path = test_support::SharedDataPath("fresh/satty-4-far.json");
  if (path.empty()) GTEST_SKIP() << "fresh/satty-4-far.json of the shared data is not here";
  const absl::StatusOr<ObjectScene> scene = LoadFreshScene(path, 20);
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_EQ(scene->name, "satty-4-far");
  EXPECT_EQ(scene->length_unit, "mm");
  EXPECT_EQ(scene->image_width, 800);
  EXPECT_EQ(scene->image_height, 720);
  EXPECT_NEAR(scene->camera.K(0, 0), 1289.07, 0.01);
  ASSERT_EQ(scene->landmarks.size(), 18u);
  ASSERT_EQ(scene->poses.size(), 20u);
  ASSERT_EQ(scene->keypoints.size(), 20u);
  for (size_t k = 0; k < scene->poses.size(); ++k) {
    const std::vector<Eigen::Vector2d> projected =
        geometry::ProjectToPixels(scene->camera, scene->poses[k], scene->landmarks);
    ASSERT_EQ(scene->keypoints[k].size(), 18u);
    for (size_t i = 0; i < projected.size(); ++i) {
      EXPECT_LT((projected[i] - scene->keypoints[k][i]).norm(), 1e-6) << "pose " << k;
    }
  }
  // Evenly spread: distinct frames, and asking for more than there are keeps all 273.
  EXPECT_NE(scene->poses[0].t, scene->poses[1].t);
  const absl::StatusOr<ObjectScene> all = LoadFreshScene(path, 100000);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->poses.size(), 273u);
}

TEST(FreshDatasetTest, ReportsMissingAndMalformedFiles) {
  const std::string missing = TempPath("no-such-fresh-file.json");
  const absl::StatusOr<ObjectScene> not_found = LoadFreshScene(missing, 5);
  EXPECT_EQ(not_found.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(not_found.status().message().find(missing), absl::string_view::npos);

  const std::string bad_json = TempPath("bad-fresh.json");
  std::ofstream(bad_json) << "{\"landmarks_3d\": [[1, 2, 3], ";
  EXPECT_EQ(LoadFreshScene(bad_json, 5).status().code(), absl::StatusCode::kInvalidArgument);

  const std::string bad_field = TempPath("bad-field-fresh.json");
  std::ofstream(bad_field) << R"({"landmarks_3d": [[1, 2, 3]],
      "intrinsics": [[1000, 0, 400], [0, 1000, 360], [0, 0, 1]],
      "annotations": [{"pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 500], [0, 0, 0, 1]],
                       "keypoints": [[1, 2], [3, 4]]}]})";
  const absl::Status field_status = LoadFreshScene(bad_field, 5).status();
  EXPECT_EQ(field_status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(field_status.message().find("annotations[0].keypoints"), absl::string_view::npos)
      << field_status;
  std::remove(bad_json.c_str());
  std::remove(bad_field.c_str());
}

ExperimentReport SmallReport() {
  ExperimentReport report;
  for (const std::string method : {"RobustPnP-EPnP", "NeuroPnP"}) {
    for (const double eta : {0.1, 0.3, 0.5}) {
      ExperimentRow row{.object = "fresh-satellite",
                        .setting = "fresh",
                        .length_unit = "mm",
                        .method = method,
                        .backend = "x",
                        .outlier_ratio = eta,
                        .stats = {}};
      row.stats.auc = {1.0 - eta / 10, 0.01};
      row.stats.rotation_error_deg = {eta, eta / 4};
      row.stats.translation_error = {10 * eta, eta};
      row.stats.per_run.resize(2);
      report.rows.push_back(row);
    }
  }
  return report;
}

TEST(ReportTest, WritesPngAndFailsCleanlyOnBadPath) {
  const ExperimentReport report = SmallReport();
  const std::string path = TempPath("eval_test_plot.png");
  const absl::Status written = WritePlotPng(report, path);
  ASSERT_TRUE(written.ok()) << written;
  std::ifstream file(path, std::ios::binary);
  char signature[8] = {};
  file.read(signature, 8);
  EXPECT_EQ(std::string(signature + 1, 3), "PNG");
  EXPECT_GT(std::filesystem::file_size(path), 1000u);
  std::remove(path.c_str());

  EXPECT_FALSE(WritePlotPng(report, TempPath("no-such-dir/plot.png")).ok());
  EXPECT_EQ(WritePlotPng(ExperimentReport{}, path).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ReportTest, TableAndJsonHaveEveryRow) {
  const ExperimentReport report = SmallReport();
  const std::string table = FormatTable(report);
  EXPECT_NE(table.find("fresh-satellite"), std::string::npos);
  EXPECT_NE(table.find("NeuroPnP"), std::string::npos);
  EXPECT_NE(table.find("trans err (mm)"), std::string::npos);
  ExperimentConfig config;
  const nlohmann::json json = ReportToJson(report, config);
  ASSERT_EQ(json["rows"].size(), 6u);
  EXPECT_EQ(json["rows"][0]["method"], "RobustPnP-EPnP");
  EXPECT_EQ(json["config"]["runs"], 10);
  EXPECT_DOUBLE_EQ(json["rows"][1]["auc"]["mean"].get<double>(), 0.97);
}

}  // namespace
}  // namespace neuropose::eval
