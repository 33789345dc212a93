// cli_support.hpp — runs the real `magcal` binary for the CLI tests: argv, stdin from a file,
// stdout/stderr captured in files, environment overrides, a bounded wait. Plus seeded CSV
// recordings from the simulator (magcal_sim) with their ground truth.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magcal/fit.hpp"
#include "magcal/sim.hpp"
#include "magcal/sim_imu.hpp"
#include "magcal/wire.hpp"

extern char** environ;

namespace magcal::clitest {

using nlohmann::json;

// A CLI call that takes longer than this is hung (every call in these tests is < 1 s normally;
// the margin is for a loaded 2-core machine).
inline constexpr std::chrono::seconds kRunTimeout{60};

struct RunResult {
  int exit_code = -1;  // -1: killed / did not exit normally
  std::string out;
  std::string err;
  std::vector<std::string> err_lines() const {
    std::vector<std::string> lines;
    std::istringstream in(err);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    return lines;
  }
  json out_json() const { return json::parse(out, nullptr, false); }
};

inline std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void write_all(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
}

// A private temporary directory, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "magcal-cli-XXXXXX").string();
    if (::mkdtemp(tmpl.data())) path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// Runs MAGCAL_CLI_BINARY with `args`; stdin from `stdin_path` (or /dev/null). The environment is
// the test's own minus MAGCAL_SERVER/MAGCAL_TOKEN, plus `env`.
inline RunResult run_cli(const std::vector<std::string>& args, const TempDir& dir,
                         const std::map<std::string, std::string>& env = {},
                         const std::optional<std::filesystem::path>& stdin_path = std::nullopt) {
  RunResult result;
  static int counter = 0;
  const auto out_path = dir / ("out." + std::to_string(++counter));
  const auto err_path = dir / ("err." + std::to_string(counter));
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  const std::string in = stdin_path ? stdin_path->string() : "/dev/null";
  posix_spawn_file_actions_addopen(&actions, 0, in.c_str(), O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0600);
  posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0600);

  std::vector<std::string> argv_s{MAGCAL_CLI_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::map<std::string, std::string> merged;
  for (char** e = environ; *e; ++e) {
    std::string kv(*e);
    const auto eq = kv.find('=');
    if (eq != std::string::npos) merged[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  merged.erase("MAGCAL_SERVER");
  merged.erase("MAGCAL_TOKEN");
  for (const auto& [k, v] : env) merged[k] = v;
  std::vector<std::string> env_s;
  for (const auto& [k, v] : merged) env_s.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    ADD_FAILURE() << "cannot start " << argv[0] << ": " << std::strerror(rc);
    return result;
  }
  const auto deadline = std::chrono::steady_clock::now() + kRunTimeout;
  int status = 0;
  while (true) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      ADD_FAILURE() << "magcal did not finish within " << kRunTimeout.count() << " s";
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  result.out = read_all(out_path);
  result.err = read_all(err_path);
  return result;
}

// A failing command must say why in exactly one line that starts with "magcal: ".
inline void expect_one_line_reason(const RunResult& r, const std::string& contains = "") {
  const auto lines = r.err_lines();
  ASSERT_EQ(lines.size(), 1u) << "stderr: " << r.err;
  EXPECT_EQ(lines[0].rfind("magcal: ", 0), 0u) << lines[0];
  if (!contains.empty()) {
    EXPECT_NE(lines[0].find(contains), std::string::npos) << lines[0];
  }
}

// A seeded recording written as CSV with a header, plus its ground truth.
inline sim::SimData write_recording(
    const std::filesystem::path& path, std::uint64_t seed, std::size_t samples = 600,
    sim::Trajectory trajectory = sim::Trajectory::random_orientations,
    const sim::Device& device = {}) {
  sim::Options o;
  o.seed = seed;
  o.samples = samples;
  o.trajectory = trajectory;
  sim::SimData data = sim::simulate(device, o);
  write_all(path, wire::samples_to_csv(data.raw));  // with an x,y,z header
  return data;
}

// The simulated MPU-9250 of the alignment tests: the default device (50 µT, dip 60°), the
// datasheet axis map "+y,+x,-z" plus a 1–3° mounting error (seeded), magnetometer σ 0.5 µT,
// accelerometer σ 3 mg in m/s², written as a 6-column CSV (header mx,my,mz,ax,ay,az).
inline constexpr double kImuMagNoiseUt = 0.5;
inline sim::ImuData write_imu_recording(
    const std::filesystem::path& path, std::uint64_t seed, std::size_t samples = 600,
    sim::Trajectory trajectory = sim::Trajectory::random_orientations) {
  sim::ImuOptions o;
  o.mag.seed = seed;
  o.mag.samples = samples;
  o.mag.trajectory = trajectory;
  o.mag.noise = kImuMagNoiseUt;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), seed);
  sim::ImuData data = sim::simulate_imu(sim::Device{}, o);
  write_all(path, wire::recording_to_csv(data.mag.raw, data.accel));
  return data;
}

// Parses comma-separated rows of numbers (skipping a first line that is not numbers) into
// vectors of their values.
inline std::vector<std::vector<double>> parse_wide_rows(const std::string& text) {
  std::vector<std::vector<double>> rows;
  std::istringstream in(text);
  std::string line;
  for (bool first = true; std::getline(in, line); first = false) {
    if (first && !line.empty() && std::isalpha(static_cast<unsigned char>(line[0]))) continue;
    std::vector<double> row;
    std::istringstream fields(line);
    for (std::string field; std::getline(fields, field, ',');)
      row.push_back(std::strtod(field.c_str(), nullptr));
    rows.push_back(std::move(row));
  }
  return rows;
}

// Parses "x,y,z" rows (skipping a header) into vectors.
inline std::vector<Vec3> parse_rows(const std::string& text, bool* had_header = nullptr) {
  std::vector<Vec3> rows;
  std::istringstream in(text);
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    if (first && had_header) *had_header = line == "x,y,z";
    if (first && line == "x,y,z") {
      first = false;
      continue;
    }
    first = false;
    Vec3 v{};
    std::size_t at = 0;
    for (int i = 0; i < 3; ++i) {
      const auto comma = line.find(',', at);
      v[i] = std::strtod(line.substr(at, comma - at).c_str(), nullptr);
      at = comma + 1;
    }
    rows.push_back(v);
  }
  return rows;
}

inline double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

}  // namespace magcal::clitest
