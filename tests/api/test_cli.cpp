// The command line as a user meets it: exit codes, nothing written on bad input, and
// `analyze` giving the same bed metrics as the run that wrote the state.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

using json = nlohmann::json;

namespace {

// Runs the spreadsense binary with argv (no shell), stdout to `out_file`; returns the exit code.
int run(const std::vector<std::string>& args, const std::string& out_file = "/dev/null") {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv;
    std::string bin = SS_BINARY;
    argv.push_back(bin.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    FILE* f = std::freopen(out_file.c_str(), "w", stdout);
    (void)f;
    std::freopen("/dev/null", "w", stderr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string tmpdir() {
  char t[] = "/tmp/ss_cli_XXXXXX";
  return ::mkdtemp(t);
}

json read_json(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return json::parse(ss.str());
}

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

}  // namespace

TEST(Cli, InvalidSceneExitsTwoAndWritesNothing) {
  const std::string d = tmpdir();
  std::ofstream(d + "/bad.json") << R"({"kind": "collision", "radii_um": [10, 10]})";
  EXPECT_EQ(run({"sim", d + "/bad.json", "--out", d + "/out"}), 2);
  EXPECT_FALSE(exists(d + "/out"));
  std::ofstream(d + "/garbage.json") << "{not json";
  EXPECT_EQ(run({"sim", d + "/garbage.json", "--out", d + "/out"}), 2);
  EXPECT_EQ(run({"sim", d + "/missing.json", "--out", d + "/out"}), 2);
  EXPECT_FALSE(exists(d + "/out"));
  EXPECT_EQ(run({"frobnicate"}), 2);
}

TEST(Cli, ANumberTooLargeForADoubleIsInvalidInputNotACrash) {
  // 1e400 is valid JSON grammar but overflows a double: nlohmann throws out_of_range, which
  // once escaped as an uncaught exception (abort, exit by SIGABRT) from sim and worker.
  const std::string d = tmpdir();
  std::ofstream(d + "/big.json") << R"({"kind": "function", "name": "ishigami", "x1": 1e400,
                                       "x2": 0, "x3": 0})";
  EXPECT_EQ(run({"sim", d + "/big.json", "--out", d + "/out"}), 2);
  EXPECT_FALSE(exists(d + "/out"));
  EXPECT_EQ(run({"worker", "--job", d + "/big.json", "--out", d + "/w"}), 2);
  EXPECT_FALSE(exists(d + "/w/result.json"));
}

TEST(Cli, UnstableRunExitsThree) {
  const std::string d = tmpdir();
  ASSERT_EQ(run({"scene", "--preset", "collision"}, d + "/c.json"), 0);
  json s = read_json(d + "/c.json");
  s["normal_velocity_m_s"] = 60.0;
  std::ofstream(d + "/fast.json") << s.dump();
  EXPECT_EQ(run({"sim", d + "/fast.json", "--out", d + "/out"}), 3);
  const json r = read_json(d + "/out/result.json");
  EXPECT_EQ(r["status"], "unstable");
  EXPECT_FALSE(r["reason"].get<std::string>().empty());
}

TEST(Cli, AnalyzeOfTheFinalStateReproducesTheRunsBedMetrics) {
  const std::string d = tmpdir();
  ASSERT_EQ(run({"scene", "--preset", "spreading-smoke"}, d + "/s.json"), 0);
  ASSERT_EQ(run({"sim", d + "/s.json", "--out", d + "/run"}), 0);
  ASSERT_TRUE(exists(d + "/run/final_state.data"));
  ASSERT_EQ(run({"analyze", d + "/run/final_state.data", "--scene", d + "/s.json", "--out", d + "/an"}), 0);
  const json a = read_json(d + "/run/result.json")["metrics"];
  const json b = read_json(d + "/an/result.json")["metrics"];
  for (const char* k : {"H_mean_um", "H_std_um", "phi_mean", "phi_std", "empty_boxes", "particles_deposited"})
    EXPECT_EQ(a[k], b[k]) << k;
  EXPECT_EQ(a["H_map_um"], b["H_map_um"]);
  EXPECT_EQ(a["D43_profile"], b["D43_profile"]);
  // A non-spreading scene has no bed geometry: refused.
  ASSERT_EQ(run({"scene", "--preset", "collision"}, d + "/c.json"), 0);
  EXPECT_EQ(run({"analyze", d + "/run/final_state.data", "--scene", d + "/c.json", "--out", d + "/an2"}), 2);
}

TEST(Cli, EstimatePrintsParticlesStepsAndTime) {
  const std::string d = tmpdir();
  ASSERT_EQ(run({"scene", "--preset", "spreading-quick", "--estimate"}, d + "/e.json"), 0);
  const json e = read_json(d + "/e.json");
  EXPECT_GT(e["particles"].get<double>(), 100);
  EXPECT_GT(e["steps"]["total"].get<double>(), 1000);
  EXPECT_GT(e["wall_time_s"].get<double>(), 0);
}

TEST(Cli, EstimateOfASceneFileFollowsItsKnobs) {
  const std::string d = tmpdir();
  ASSERT_EQ(run({"scene", "--preset", "spreading-smoke"}, d + "/smoke.json"), 0);
  ASSERT_EQ(run({"scene", "--preset", "spreading-smoke", "--estimate"}, d + "/p.json"), 0);
  ASSERT_EQ(run({"scene", "--file", d + "/smoke.json", "--estimate"}, d + "/f.json"), 0);
  const json p = read_json(d + "/p.json"), f = read_json(d + "/f.json");
  EXPECT_EQ(p["particles"], f["particles"]);
  EXPECT_EQ(p["steps"], f["steps"]);
  // Halving the time-step fraction doubles every phase's steps (dt = fraction * Rayleigh time).
  json s = read_json(d + "/smoke.json");
  s["dt_fraction"] = s["dt_fraction"].get<double>() / 2;
  std::ofstream(d + "/half.json") << s.dump();
  ASSERT_EQ(run({"scene", "--file", d + "/half.json", "--estimate"}, d + "/h.json"), 0);
  const json h = read_json(d + "/h.json");
  EXPECT_NEAR(h["steps"]["total"].get<double>(), 2 * f["steps"]["total"].get<double>(), 3);
  EXPECT_EQ(h["particles"], f["particles"]);
  // --file needs --estimate (a file is already a scene), and a bad file is refused.
  EXPECT_EQ(run({"scene", "--file", d + "/smoke.json"}), 2);
  std::ofstream(d + "/bad.json") << "{\"kind\": \"spreading\"}";
  EXPECT_EQ(run({"scene", "--file", d + "/bad.json", "--estimate"}), 2);
}
