// client_latency ADDRESS CALLS: the C++ client library's unary latency against a running
// neuroposed (opencv-epnp on a 16-point problem with two outliers), as one JSON line with the
// p50 and p90 in ms. bench/client_bench.py runs it beside the Python client on the same daemon.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "neuropose/client.h"

namespace {

neuropose::client::Problem RandomScene() {
  std::mt19937_64 rng(0);
  std::uniform_real_distribution<double> coordinate(-0.1, 0.1);
  neuropose::client::Problem problem;
  problem.K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  problem.threshold_px = 4;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d t(0.05, -0.02, 0.8);
  for (int i = 0; i < 16; ++i) {
    const Eigen::Vector3d X(coordinate(rng), coordinate(rng), coordinate(rng));
    problem.points3d.push_back(X);
    problem.points2d.push_back((problem.K * (R * X + t)).hnormalized());
  }
  problem.points2d[3] += Eigen::Vector2d(80, -60);
  problem.points2d[9] += Eigen::Vector2d(-120, 40);
  return problem;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: client_latency ADDRESS CALLS\n");
    return 2;
  }
  const int calls = std::atoi(argv[2]);
  auto client = neuropose::client::Client::Connect({.address = argv[1]});
  if (!client.ok() || calls < 1) {
    std::fprintf(stderr, "client_latency: bad address or CALLS\n");
    return 2;
  }
  const neuropose::client::Problem problem = RandomScene();
  const neuropose::client::SolveOptions options{.backend = "opencv-epnp", .seed = 1};
  std::vector<double> ms;
  for (int i = 0; i < calls + 20; ++i) {  // the first 20 warm the channel up
    const auto start = std::chrono::steady_clock::now();
    const auto result = (*client)->Solve(problem, options);
    const auto end = std::chrono::steady_clock::now();
    if (!result.ok()) {
      std::fprintf(stderr, "client_latency: %s\n", std::string(result.status().message()).c_str());
      return 1;
    }
    if (i >= 20) ms.push_back(std::chrono::duration<double, std::milli>(end - start).count());
  }
  std::sort(ms.begin(), ms.end());
  std::printf("{\"calls\": %d, \"p50_ms\": %.4f, \"p90_ms\": %.4f}\n", calls, ms[ms.size() / 2],
              ms[ms.size() * 9 / 10]);
  return 0;
}
