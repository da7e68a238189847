// The objects SPose models are trained on (objects/object_catalog.h) and models whose landmarks
// stay in the reference data (pipeline/pose_model.h): read from the file they name, refused
// clearly when it is missing, and left unserved by the daemon rather than failing it. The
// synthetic FRESH-shaped file written here needs no ../shared/data; the real files are checked
// when present.
#include "sim/object_catalog.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geometry/metrics.h"
#include "io/json_numbers.h"
#include "objects/object_catalog.h"
#include "pipeline/pose_model.h"
#include "server/event_stream.h"
#include "sim/random_trajectory.h"
#include "spose/architectures.h"
#include "spose/model_file.h"

namespace neuropose {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("neuropose_" + name + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A FRESH-shaped annotation file: a 100 mm box as the wireframe, its corners as landmarks, two
// annotated poses at 673 mm.
nlohmann::json SyntheticFresh() {
  nlohmann::json points = nlohmann::json::array(), landmarks = nlohmann::json::array();
  for (int i = 0; i < 8; ++i) {
    const nlohmann::json p = {(i & 1) ? 50.0 : -50.0, (i & 2) ? 40.0 : -40.0, (i & 4) ? 30.0 : 0.0};
    points.push_back(p);
    landmarks.push_back(p);
  }
  const nlohmann::json faces = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                                {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  nlohmann::json annotations = nlohmann::json::array();
  for (const double angle : {0.0, 0.5}) {
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
    nlohmann::json pose = nlohmann::json::array();
    for (int row = 0; row < 3; ++row) {
      pose.push_back({r(row, 0), r(row, 1), r(row, 2), row == 2 ? 673.0 : 0.0});
    }
    pose.push_back({0, 0, 0, 1});
    annotations.push_back({{"pose", pose}});
  }
  return {{"landmarks_3d", landmarks},
          {"wireframe_points", points},
          {"wireframe_faces", faces},
          {"intrinsics", {{1289.07, 0, 400}, {0, 1289.07, 360}, {0, 0, 1}}},
          {"annotations", annotations}};
}

void WriteJson(const fs::path& path, const nlohmann::json& doc) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << doc.dump();
}

// A model of the FRESH object that names its reference file instead of holding landmarks.
void WriteFreshModel(const fs::path& dir, int landmarks) {
  spose::SPoseModel model{
      spose::SmallSPose(
          {.input_height = 90, .input_width = 100, .input_pool = 8, .landmarks = landmarks}, 4),
      nlohmann::json::object()};
  model.metadata["scene"] = "fresh";
  model.metadata["dataset"] = "fresh/satty-4-far.json";
  model.metadata["camera"] = {
      {"width", 800}, {"height", 720}, {"K", {{1289.07, 0, 400}, {0, 1289.07, 360}, {0, 0, 1}}}};
  ASSERT_TRUE(spose::SaveModel(model, dir.string()).ok());
}

class SharedDataDir {
 public:
  explicit SharedDataDir(const fs::path& dir) {
    if (const char* old = std::getenv("NEUROPOSE_SHARED_DATA"); old != nullptr) old_ = old;
    setenv("NEUROPOSE_SHARED_DATA", dir.c_str(), 1);
  }
  ~SharedDataDir() { setenv("NEUROPOSE_SHARED_DATA", old_.c_str(), 1); }

 private:
  std::string old_;
};

TEST(ObjectCatalog, FarthestPointSamplingPicksTheBoxCornersFirst) {
  objects::TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
  }
  // Face centres: nearer the centroid than any corner.
  for (int axis = 0; axis < 3; ++axis) {
    for (const double side : {-1.0, 1.0}) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      c[axis] = side;
      mesh.vertices.push_back(c);
    }
  }
  mesh.triangles.push_back({0, 1, 2});
  const std::vector<Eigen::Vector3d> eight = objects::FarthestPointLandmarks(mesh, 8);
  ASSERT_EQ(eight.size(), 8u);
  for (const Eigen::Vector3d& p : eight) EXPECT_DOUBLE_EQ(p.cwiseAbs().sum(), 3.0) << p.transpose();
  // The first is vertex 0 (ties to the lower index), the second its opposite corner.
  EXPECT_EQ(eight[0], mesh.vertices[0]);
  EXPECT_EQ(eight[1], mesh.vertices[7]);
  EXPECT_EQ(objects::FarthestPointLandmarks(mesh, 100).size(), 14u);  // every vertex, once
}

TEST(ObjectCatalog, UnknownAndMissingObjectsSayWhat) {
  EXPECT_EQ(sim::LoadSimObject("teapot").status().code(), absl::StatusCode::kInvalidArgument);
  const absl::Status missing = sim::LoadSimObject("fresh", "/nonexistent/fresh.json").status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("/nonexistent/fresh.json"), std::string::npos) << missing;
  EXPECT_NE(missing.message().find("--dataset"), std::string::npos) << missing;
  absl::StatusOr<sim::SimObject> builtin = sim::LoadSimObject("builtin");
  ASSERT_TRUE(builtin.ok());
  EXPECT_EQ(builtin->landmarks.size(), 17u);
  EXPECT_TRUE(builtin->dataset.empty());
  EXPECT_TRUE(builtin->motion.start_attitudes.empty());
}

TEST(ObjectCatalog, FreshShapedFileGivesMeshLandmarksCameraAndAttitudes) {
  const fs::path dir = TempDir("catalog");
  WriteJson(dir / "f.json", SyntheticFresh());
  absl::StatusOr<sim::SimObject> fresh = sim::LoadSimObject("fresh", (dir / "f.json").string());
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  EXPECT_EQ(fresh->landmarks.size(), 8u);
  EXPECT_EQ(fresh->camera.width, 800);
  EXPECT_EQ(fresh->camera.height, 720);
  EXPECT_EQ(fresh->mesh.triangles.size(), 12u);
  ASSERT_EQ(fresh->motion.start_attitudes.size(), 2u);
  // Random trajectories start within the spread of an annotated attitude, at the depths given.
  std::mt19937_64 rng(4);
  for (int i = 0; i < 50; ++i) {
    const sim::PoseTrajectory trajectory = sim::RandomTrajectory(fresh->camera, fresh->motion, rng);
    const geometry::Pose start = trajectory.At(0);
    double nearest = 180;
    for (const Eigen::Matrix3d& anchor : fresh->motion.start_attitudes) {
      nearest = std::min(nearest, geometry::RotationErrorDeg(start.R, anchor));
    }
    EXPECT_LE(nearest, fresh->motion.attitude_spread_deg + 1e-9);
    EXPECT_GE(start.t.z(), fresh->motion.min_depth - 1e-9);
    EXPECT_LE(start.t.z(), fresh->motion.max_depth + 1e-9);
  }
  WriteJson(dir / "bad.json", {{"landmarks_3d", {{1, 2, 3}}}});
  EXPECT_EQ(sim::LoadSimObject("fresh", (dir / "bad.json").string()).status().code(),
            absl::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

TEST(ObjectCatalog, RealReferenceFiles) {
  const fs::path shared = objects::SharedDataDirectory();
  if (!fs::exists(shared / objects::DatasetFileOf("fresh")) ||
      !fs::exists(shared / objects::DatasetFileOf("mustard"))) {
    GTEST_SKIP() << "reference data absent under " << shared;
  }
  absl::StatusOr<sim::SimObject> fresh = sim::LoadSimObject("fresh");
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  EXPECT_EQ(fresh->landmarks.size(), 18u);
  EXPECT_EQ(fresh->motion.start_attitudes.size(), 273u);
  for (const Eigen::Matrix3d& r : fresh->motion.start_attitudes) {
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_NEAR(r.determinant(), 1, 1e-9);
  }
  absl::StatusOr<sim::SimObject> mustard = sim::LoadSimObject("mustard");
  ASSERT_TRUE(mustard.ok()) << mustard.status();
  ASSERT_EQ(mustard->landmarks.size(), 24u);
  EXPECT_EQ(mustard->camera.intrinsics.distortion.size(), 5u);
  // Spread over the bottle (about 0.1 x 0.07 x 0.19 m): no two closer than 1.5 cm.
  for (size_t i = 0; i < mustard->landmarks.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      EXPECT_GT((mustard->landmarks[i] - mustard->landmarks[j]).norm(), 0.015) << i << ", " << j;
    }
  }
}

TEST(PoseModelDataset, LandmarksComeFromTheNamedFileAndItsAbsenceIsNamed) {
  const fs::path root = TempDir("dataset_model");
  WriteFreshModel(root / "models" / "fresh", 8);
  const fs::path data = root / "data";
  {
    // Default path: the shared data directory's fresh/satty-4-far.json, which is missing.
    const SharedDataDir env(data);
    absl::StatusOr<pipeline::PoseModel> missing =
        pipeline::FindPoseModel("fresh", (root / "models").string());
    EXPECT_EQ(missing.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_NE(missing.status().message().find("satty-4-far.json"), std::string::npos);
    EXPECT_NE(missing.status().message().find("--dataset"), std::string::npos);
    // The daemon serves the rest and says why this one is not served.
    std::vector<std::string> unavailable;
    absl::StatusOr<server::ServedModels> served =
        server::LoadServedModels((root / "models").string(), &unavailable);
    ASSERT_TRUE(served.ok()) << served.status();
    EXPECT_TRUE(served->empty());
    ASSERT_EQ(unavailable.size(), 1u);
    EXPECT_NE(unavailable[0].find("fresh"), std::string::npos);

    WriteJson(data / "fresh" / "satty-4-far.json", SyntheticFresh());
    absl::StatusOr<pipeline::PoseModel> found =
        pipeline::FindPoseModel("fresh", (root / "models").string());
    ASSERT_TRUE(found.ok()) << found.status();
    EXPECT_EQ(found->scene, "fresh");
    EXPECT_EQ(found->dataset, (data / "fresh" / "satty-4-far.json").string());
    ASSERT_EQ(found->points3d.size(), 8u);
    EXPECT_EQ(found->points3d[7], Eigen::Vector3d(50, 40, 30));
    served = server::LoadServedModels((root / "models").string());
    ASSERT_TRUE(served.ok()) << served.status();
    EXPECT_EQ(served->count("fresh"), 1u);
  }
  // --dataset: another file, here one whose landmark count does not match the network's.
  nlohmann::json other = SyntheticFresh();
  other["landmarks_3d"].erase(0);
  WriteJson(root / "other.json", other);
  absl::StatusOr<pipeline::PoseModel> mismatch =
      pipeline::FindPoseModel("fresh", (root / "models").string(), (root / "other.json").string());
  EXPECT_EQ(mismatch.status().code(), absl::StatusCode::kInvalidArgument);
  fs::remove_all(root);
}

}  // namespace
}  // namespace neuropose
