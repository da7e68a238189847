// The neuropose binary as a user runs it: a real process, JSON Lines on stdin.
#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "tests/run_command.h"

namespace {

using CliRun = neuropose::test_support::CommandRun;

// Runs the CLI with `args`, feeding `input` on stdin (through a file, so no pipe can block).
CliRun RunCli(const std::string& args, const std::string& input) {
  // CTest runs test cases as parallel processes: one input file per process.
  const std::string input_path =
      ::testing::TempDir() + "/cli_input_" + std::to_string(getpid()) + ".jsonl";
  std::ofstream(input_path) << input;
  const std::string command =
      std::string(NEUROPOSE_CLI) + " " + args + " < " + input_path + " 2>&1";
  return neuropose::test_support::RunCommand(command);
}

std::vector<nlohmann::json> Lines(const std::string& out) {
  std::vector<nlohmann::json> lines;
  size_t start = 0;
  while (start < out.size()) {
    const size_t end = out.find('\n', start);
    lines.push_back(nlohmann::json::parse(out.substr(start, end - start)));
    start = end == std::string::npos ? out.size() : end + 1;
  }
  return lines;
}

// A noise-free cube-with-extras problem: f = 800, the object 5 m in front of the camera.
std::string GoodLine(const std::string& id) {
  nlohmann::json points2d = nlohmann::json::array(), points3d = nlohmann::json::array();
  const double X[][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1},
                         {1, -1, 1},   {1, 1, 1},   {-1, 1, 1}, {0, 0, 1.5}, {0.5, -0.3, 0.2}};
  for (const auto& p : X) {
    const double z = p[2] + 5;
    points3d.push_back({p[0], p[1], p[2]});
    points2d.push_back({800 * p[0] / z + 320, 800 * p[1] / z + 240});
  }
  return nlohmann::json{{"id", id},
                        {"K", {{800, 0, 320}, {0, 800, 240}, {0, 0, 1}}},
                        {"points2d", points2d},
                        {"points3d", points3d},
                        {"threshold", 2.0}}
      .dump();
}

class CliBackendTest : public ::testing::TestWithParam<std::string> {};

TEST_P(CliBackendTest, SolvesEveryLineInOrder) {
  const CliRun run = RunCli("solve --backend " + GetParam() +
                                " --hypotheses 20 --inverse_iterations 10 "
                                "--gradient_steps 200 --seed 4",
                            GoodLine("a") + "\n" + GoodLine("b") + "\n");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const auto lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0]["id"], "a");
  EXPECT_EQ(lines[1]["id"], "b");
  for (const auto& line : lines) {
    EXPECT_TRUE(line["ok"]);
    EXPECT_EQ(line["backend"], GetParam());
    EXPECT_EQ(line["inliers"].size(), 10u);
    EXPECT_NEAR(line["t"][2].get<double>(), 5.0, 1e-6);
    EXPECT_NEAR(line["R"][0][0].get<double>(), 1.0, 1e-6);
    EXPECT_GE(line["time_ms"].get<double>(), 0.0);
  }
  // solve runs v2, which verifies by reprojection: N depth neurons beyond the paper's 16N + 15.
  if (GetParam() == "cpu") {
    EXPECT_EQ(lines[0]["network"]["neurons"], 17 * 10 + 15);
  }
  if (GetParam() == "loihi2") {
    const auto& chip = lines[0]["chip"];
    EXPECT_EQ(chip["source"], "modeled");
    EXPECT_GT(chip["chip_time_s"].get<double>(), 0.0);
    EXPECT_GT(chip["dynamic_energy_j"].get<double>(), 0.0);
    EXPECT_GE(chip["cores"].get<int>(), 1);
    EXPECT_GE(chip["problems_per_chip"].get<int>(), 1);
    EXPECT_EQ(lines[0]["network"]["neurons"], 14 * 10 + 15);  // the factored layout, depths
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, CliBackendTest,
                         ::testing::Values("cpu", "loihi2", "opencv-epnp", "opencv-lm",
                                           "opencv-p3p", "opencv-usac", "opengv"),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           std::string name = param.param;
                           std::erase(name, '-');
                           return name;
                         });

TEST(Cli, BadLinesGetInBandErrorsAndTheRestIsSolved) {
  const std::string input =
      "{not json\n" + std::string("{\"id\": \"noK\", \"points2d\": [], \"points3d\": []}\n") +
      GoodLine("good") + "\n" +
      R"({"id": "nan", "K": [[800,0,320],[0,800,240],[0,0,1]], "points2d": [["NaN", 1]], "points3d": [[1,2,3]]})" +
      "\n" +
      R"({"id": "few", "K": [[800,0,320],[0,800,240],[0,0,1]], "points2d": [[1,1],[2,2]], "points3d": [[1,2,3],[1,2,4]]})" +
      "\n" +
      R"({"id": "singular", "K": [[0,0,320],[0,800,240],[0,0,1]], "points2d": [[1,1],[2,1],[3,1],[4,1],[5,2],[6,3]], "points3d": [[1,2,3],[2,2,4],[3,1,2],[0,4,3],[1,1,1],[2,5,2]]})" +
      "\n";
  const CliRun run = RunCli("solve --backend opencv-epnp", input);
  EXPECT_EQ(run.exit_code, 3) << run.out;
  const auto lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 6u) << run.out;
  EXPECT_FALSE(lines[0]["ok"]);
  EXPECT_TRUE(lines[0]["id"].is_null());
  EXPECT_EQ(lines[1]["error"], "missing \"K\"");
  EXPECT_TRUE(lines[2]["ok"]);
  EXPECT_NE(lines[3]["error"].get<std::string>().find("must hold numbers"), std::string::npos);
  EXPECT_NE(lines[4]["error"].get<std::string>().find("at least 6"), std::string::npos);
  EXPECT_NE(lines[5]["error"].get<std::string>().find("singular"), std::string::npos);
}

TEST(Cli, UsageErrorsAreOneLineAndExitOne) {
  CliRun run = RunCli("solve --backend loihi9", "");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.out.find("unknown backend 'loihi9'"), std::string::npos) << run.out;
  run = RunCli("solve --input /nonexistent/problems.jsonl", "");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.out.find("cannot read"), std::string::npos);
  run = RunCli("frobnicate", "");
  EXPECT_EQ(run.exit_code, 1);
  run = RunCli("solve --verification=fuzzy", "");
  EXPECT_EQ(run.exit_code, 1);
  run = RunCli("solve --depth_weight=guessed", "");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.out.find("--depth_weight must be constant or estimated"), std::string::npos)
      << run.out;
  run = RunCli("solve --network v3", "");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.out.find("--network must be paper or v2"), std::string::npos) << run.out;
  run = RunCli("solve --network paper --sample_size 8", "");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.out.find("--sample_size needs --network v2"), std::string::npos) << run.out;
}

TEST(Cli, V2SolvesAndRefusesSamplesLargerThanTheProblem) {
  CliRun run = RunCli("solve --network v2 --seed 4", GoodLine("a") + "\n");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  auto lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_TRUE(lines[0]["ok"]);
  EXPECT_EQ(lines[0]["inliers"].size(), 10u);
  EXPECT_NEAR(lines[0]["t"][2].get<double>(), 5.0, 1e-6);
  // solve's own network is v2; the paper's is one flag away (16N + 15 neurons, no depths).
  run = RunCli("solve --network paper --hypotheses 20 --inverse_iterations 10 --gradient_steps 200",
               GoodLine("p") + "\n");
  lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 1u) << run.out;
  EXPECT_EQ(lines[0]["network"]["neurons"], 16 * 10 + 15);
  // A prior per point rides along in "weights"; a bad one is refused naming it.
  nlohmann::json weighted = nlohmann::json::parse(GoodLine("w"));
  weighted["weights"] = std::vector<double>(10, 0.5);
  nlohmann::json negative = weighted;
  negative["id"] = "n";
  negative["weights"][2] = -1;
  run = RunCli("solve --seed 4", weighted.dump() + "\n" + negative.dump() + "\n");
  lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 2u) << run.out;
  EXPECT_TRUE(lines[0]["ok"]) << run.out;
  EXPECT_EQ(lines[0]["inliers"].size(), 10u);
  EXPECT_FALSE(lines[1]["ok"]);
  EXPECT_NE(lines[1]["error"].get<std::string>().find("weights[2]"), std::string::npos) << run.out;
  run = RunCli("solve --network v2 --sample_size 11", GoodLine("b") + "\n");
  lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 1u) << run.out;
  EXPECT_FALSE(lines[0]["ok"]);
  EXPECT_NE(lines[0]["error"].get<std::string>().find("m = 11 for N = 10"), std::string::npos)
      << run.out;
  // The chip runs v2 too, and prices it.
  run = RunCli("solve --backend loihi2 --network v2 --seed 4", GoodLine("c") + "\n");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 1u) << run.out;
  EXPECT_TRUE(lines[0]["ok"]);
  EXPECT_EQ(lines[0]["inliers"].size(), 10u);
  EXPECT_NEAR(lines[0]["t"][2].get<double>(), 5.0, 1e-6);
  EXPECT_GT(lines[0]["chip"]["time_steps"].get<double>(), 0);
}

TEST(Cli, Loihi2RefusesOptionsItDoesNotModel) {
  const CliRun run = RunCli("solve --backend loihi2 --spectral_step", GoodLine("h") + "\n");
  EXPECT_EQ(run.exit_code, 3);
  const auto lines = Lines(run.out);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_FALSE(lines[0]["ok"]);
  EXPECT_NE(lines[0]["error"].get<std::string>().find("does not model the spectral step"),
            std::string::npos);
}

TEST(Cli, DemoPrintsEveryBackend) {
  const CliRun run =
      RunCli("demo --hypotheses 20 --inverse_iterations 10 --gradient_steps 200", "");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  for (const char* name :
       {"cpu (paper)", "cpu (fast)", "cpu (v2)", "loihi2", "loihi2 (v2)", "opencv-epnp",
        "opencv-lm", "opencv-p3p", "opencv-usac", "opengv", "modeled"}) {
    EXPECT_NE(run.out.find(name), std::string::npos) << name;
  }
  EXPECT_EQ(run.out.find("failed"), std::string::npos) << run.out;
}

}  // namespace
