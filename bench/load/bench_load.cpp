// bench_load — load benchmark of a running magcald over HTTP.
//
// Phases, each for --seconds at --connections concurrent keep-alive connections (one client
// thread per connection, closed loop: a thread sends its next request when the previous answer
// has arrived, so the figures are the server's throughput and latency under that concurrency):
//   upload  POST /v1/devices/load-NN/batches, JSON batches of --samples samples (default 1,000).
//           A 201 means the batch is committed (synchronous=FULL), so the latency measured here
//           is the durable-upload latency a capture client waits for.
//   fit     (only when asked, --phases upload,fit,fetch) POST /v1/fit with the same bodies: the
//           fitting part of an upload without storage — a diagnostic, no target.
//   fetch   GET /v1/devices/load-NN/calibration (the devices the upload phase wrote).
// Each phase prints requests, requests/s, p50/p99/max latency, errors (transport failures and
// any status other than the expected 201/200) and the server's resident memory: the peak (VmHWM
// of /proc/<pid>/status, since start) and the largest VmRSS sampled every 50 ms during the phase.
// Upload and fetch phases also print their cost per request, which a loaded machine distorts far
// less than a rate: the CPU time (utime + stime of /proc/PID/stat, before and after the phase) of
// the magcald processes, of this client, and with --postgres of every PostgreSQL server process
// and the WAL it wrote (pg_current_wal_lsn before and after), each divided by the requests done.
//
// By default it starts its own magcald (the binary CMake built) on a fresh temp database with
// stderr discarded (the access log would otherwise be part of what is measured). --url targets a
// server that is already running (then --pid gives RSS). The client runs on the same machine and
// competes for the same cores: on 2 cores the figures are a lower bound of the server alone.
//
// --postgres: starts a private PostgreSQL 15 server (magcal/pg_cluster.hpp: fsync=on) and
// --replicas N magcald processes (default 2) on one fresh schema of it; connection w talks to
// replica w mod N. RSS is reported per replica, and for PostgreSQL as the sum of the Pss of its
// processes (/proc/PID/smaps_rollup: shared buffers divided among the processes that map them,
// so the sum is the server's real footprint). Targets then: ≥ 600 durable uploads/s and
// ≥ 15,000 fetches/s through the replicas, no error (the machine also runs PostgreSQL).
//
// Targets: ≥ 1,000 uploads/s, ≥ 20,000 fetches/s, p99 < 20 ms, RSS ≤ 150 MB at 32
// connections. --check makes the exit status non-zero when one is missed. The upload p99 is only
// judged in open loop (--rate): in closed loop 32 connections at 1,000 uploads/s wait 32 ms on
// average by Little's law (32 / 1,000 s⁻¹), so p99 < 20 ms there would need > 1,600 uploads/s
// with no spread at all; the question a studio asks is the latency at the rate it offers.
//
// No Eigen here (httplib.h); the bodies come from magcal/bench/upload_body.hpp.
#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/bench/upload_body.hpp"
#include "magcal/latency.hpp"
#include "magcal/pg_cluster.hpp"
#include "magcal/test_server.hpp"

namespace {

using Clock = std::chrono::steady_clock;

// The service targets: a studio uploads a suit of batches per take and every capture client
// fetches calibrations, on one modest server.
constexpr double kTargetUploadsPerSecond = 1000.0;
constexpr double kTargetFetchesPerSecond = 20000.0;
constexpr double kTargetP99Ms = 20.0;
constexpr double kTargetRssMb = 150.0;
// Targets of the replicas on PostgreSQL, on the same 2 cores that also run the server.
constexpr double kPostgresTargetUploadsPerSecond = 600.0;
constexpr double kPostgresTargetFetchesPerSecond = 15000.0;
// RSS sampling period: short enough to catch a transient peak of a few hundred ms.
constexpr std::chrono::milliseconds kRssSamplePeriod{50};
// Distinct upload bodies cycled by the workers (so the server cannot benefit from identical input).
constexpr int kDistinctBodies = 16;

struct Config {
  std::string url;  // empty: start our own magcald
  long pid = 0;     // of the server behind --url, for RSS
  double seconds = 10;
  int connections = 32;
  int samples = 1000;
  int devices = 64;
  std::string phases = "upload,fetch";
  double rate = 0;  // requests/s offered over all connections (open loop); 0: closed loop
  std::vector<std::string> server_args;
  bool check = false;
  bool postgres = false;  // --postgres: replicas on a private PostgreSQL server
  int replicas = 2;       // --replicas N (with --postgres)
};

void usage() {
  std::fprintf(stderr,
               "usage: bench_load [--seconds S] [--connections N] [--samples N] [--devices N]\n"
               "                  [--phases upload,fetch] [--rate REQ_PER_S] [--url "
               "http://HOST:PORT [--pid PID]]\n"
               "                  [--server-arg ARG]... [--check] [--postgres [--replicas N]]\n");
}

std::optional<Config> parse_args(int argc, char** argv) {
  Config c;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto value = [&]() -> std::optional<std::string> {
      if (i + 1 >= argc) return std::nullopt;
      return std::string(argv[++i]);
    };
    std::optional<std::string> v;
    if (a == "--check") {
      c.check = true;
      continue;
    }
    if (a == "--postgres") {
      c.postgres = true;
      continue;
    }
    if (a == "--help" || a == "-h") return std::nullopt;
    if (!(v = value())) return std::nullopt;
    if (a == "--url")
      c.url = *v;
    else if (a == "--pid")
      c.pid = std::atol(v->c_str());
    else if (a == "--seconds")
      c.seconds = std::atof(v->c_str());
    else if (a == "--connections")
      c.connections = std::atoi(v->c_str());
    else if (a == "--samples")
      c.samples = std::atoi(v->c_str());
    else if (a == "--devices")
      c.devices = std::atoi(v->c_str());
    else if (a == "--phases")
      c.phases = *v;
    else if (a == "--rate")
      c.rate = std::atof(v->c_str());
    else if (a == "--replicas")
      c.replicas = std::atoi(v->c_str());
    else if (a == "--server-arg")
      c.server_args.push_back(*v);
    else
      return std::nullopt;
  }
  if (c.connections < 1 || c.samples < 1 || c.devices < 1 || c.seconds <= 0 || c.rate < 0 ||
      c.replicas < 1)
    return std::nullopt;
  return c;
}

using magcal::bench::upload_body;

std::optional<long> proc_kib(long pid, const std::string& key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key + ":", 0) == 0) return std::atol(line.c_str() + key.size() + 1);
  }
  return std::nullopt;
}

// Pss of a process in KiB (its share of shared pages counted once over all sharers).
long proc_kib_smaps(long pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/smaps_rollup");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("Pss:", 0) == 0) return std::atol(line.c_str() + 4);
  }
  return 0;
}

// CPU time a process has used so far (utime + stime of /proc/PID/stat), in seconds; 0 if gone.
double cpu_seconds(long pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto close = text.rfind(')');  // the command name may contain spaces
  if (close == std::string::npos) return 0;
  std::istringstream rest(text.substr(close + 2));
  // Fields after the command name, from field 3 (state) on: utime and stime are fields 14, 15.
  std::string field;
  for (int k = 3; k < 14 && rest >> field; ++k) {}
  long utime = 0, stime = 0;
  rest >> utime >> stime;
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

long parent_of(long pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto close = text.rfind(')');  // the command name may contain spaces
  if (close == std::string::npos) return 0;
  std::istringstream rest(text.substr(close + 2));
  std::string state;
  long parent = 0;
  rest >> state >> parent;
  return parent;
}

// The PostgreSQL server's processes: the postmaster (first line of postmaster.pid) and its
// children (backends, WAL writer, checkpointer, ...).
std::vector<long> server_processes(const magcal::test::PgCluster& cluster) {
  std::ifstream pid_file(cluster.folder() + "/data/postmaster.pid");
  long postmaster = 0;
  pid_file >> postmaster;
  std::vector<long> processes{postmaster};
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const long child = std::atol(entry.path().filename().c_str());
    if (child > 0 && parent_of(child) == postmaster) processes.push_back(child);
  }
  return processes;
}

// What a phase cost, beyond its wall-clock rate (which a loaded machine distorts): the CPU time
// of every process involved and the WAL PostgreSQL wrote, read before and after the phase.
struct Cost {
  std::map<long, double> magcald_cpu, server_cpu;  // by pid, seconds
  double client_cpu = 0;                           // this process (the load generator)
  std::string wal_lsn;                             // PostgreSQL's pg_current_wal_lsn()
};

Cost read_cost(const std::vector<long>& magcald_pids, const magcal::test::PgCluster* cluster) {
  Cost cost;
  for (long pid : magcald_pids) cost.magcald_cpu[pid] = cpu_seconds(pid);
  cost.client_cpu = cpu_seconds(getpid());
  if (cluster) {
    for (long pid : server_processes(*cluster)) cost.server_cpu[pid] = cpu_seconds(pid);
    std::string error;
    cost.wal_lsn =
        magcal::test::PgCluster::query(cluster->base_uri(), "SELECT pg_current_wal_lsn()", &error)
            .value_or("");
  }
  return cost;
}

// CPU seconds used between two readings; a process that started in between counts from its start.
double cpu_used(const std::map<long, double>& before, const std::map<long, double>& after) {
  double used = 0;
  for (const auto& [pid, seconds] : after) {
    const auto earlier = before.find(pid);
    used += seconds - (earlier == before.end() ? 0.0 : earlier->second);
  }
  return used;
}

// Prints the per-request cost of a phase of `requests` requests between `before` and now.
void print_cost(const Cost& before, long requests, const std::vector<long>& magcald_pids,
                const magcal::test::PgCluster* cluster) {
  const Cost after = read_cost(magcald_pids, cluster);
  const double n = static_cast<double>(std::max(requests, 1L));
  std::printf("        cost per request: magcald %.2f CPU-ms, client %.2f CPU-ms",
              1e3 * cpu_used(before.magcald_cpu, after.magcald_cpu) / n,
              1e3 * (after.client_cpu - before.client_cpu) / n);
  if (cluster) {
    std::string error;
    const std::string wal =
        magcal::test::PgCluster::query(
            cluster->base_uri(),
            "SELECT pg_wal_lsn_diff(pg_current_wal_lsn(), '" + before.wal_lsn + "')", &error)
            .value_or("0");
    std::printf(", PostgreSQL %.2f CPU-ms (%zu processes), WAL %.0f bytes",
                1e3 * cpu_used(before.server_cpu, after.server_cpu) / n, after.server_cpu.size(),
                std::atof(wal.c_str()) / n);
  }
  std::printf("\n");
}

struct PhaseResult {
  std::string name;
  long requests = 0;
  long errors = 0;
  std::string first_error;
  double seconds = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
  std::vector<long> max_rss_kib;   // per server process
  std::vector<long> peak_rss_kib;  // per server process
};

struct Target {
  std::string host;
  int port = 0;
};

// A keep-alive client as a capture client would configure it. TCP_NODELAY as curl, urllib3 and
// Go's net/http set it: httplib writes the headers and the body separately, and with Nagle on the
// body (one loopback segment) waits for the ACK of the headers, which the server delays ~40 ms.
httplib::Client make_client(const Target& target) {
  httplib::Client client(target.host, target.port);
  client.set_keep_alive(true);
  client.set_tcp_nodelay(true);
  client.set_read_timeout(30, 0);
  client.set_write_timeout(30, 0);
  return client;
}

// One phase. `request(client, worker, i)` sends one request and returns the status (or −1 on a
// transport error). Closed loop by default: a worker sends its next request when the previous
// answer is in. With rate > 0 (open loop, --rate), request i of worker w is due at
// start + (i·connections + w)/R; a worker that is behind sends at once, and latency counts from
// the due time, so waiting for a free connection is part of it (no coordinated omission).
template <class Request>
PhaseResult run_phase(const std::string& name, const Config& cfg, double rate,
                      const std::vector<Target>& targets, const std::vector<long>& pids,
                      int expected_status, Request request) {
  PhaseResult r;
  r.name = name;
  std::atomic<bool> stop{false};
  std::vector<long> max_rss(pids.size(), 0);  // written by the sampler only
  std::thread sampler([&] {
    while (!stop) {
      for (std::size_t p = 0; p < pids.size(); ++p)
        if (auto v = proc_kib(pids[p], "VmRSS")) max_rss[p] = std::max(max_rss[p], *v);
      std::this_thread::sleep_for(kRssSamplePeriod);
    }
  });
  std::vector<std::vector<double>> latencies(static_cast<std::size_t>(cfg.connections));
  std::vector<long> errors(static_cast<std::size_t>(cfg.connections), 0);
  std::mutex error_mutex;
  const auto start = Clock::now();
  const auto deadline = start + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(cfg.seconds));
  std::vector<std::thread> workers;
  for (int w = 0; w < cfg.connections; ++w) {
    workers.emplace_back([&, w] {
      httplib::Client client = make_client(targets[static_cast<std::size_t>(w) % targets.size()]);
      auto& lat = latencies[static_cast<std::size_t>(w)];
      lat.reserve(1 << 16);
      for (long i = 0; Clock::now() < deadline; ++i) {
        auto t0 = Clock::now();
        if (rate > 0) {
          const double due_s = (static_cast<double>(i) * cfg.connections + w) / rate;
          const auto due = start + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(due_s));
          if (due >= deadline) break;
          if (due > t0) std::this_thread::sleep_until(due);
          t0 = due;
        }
        std::string why;
        const int status = request(client, w, i, &why);
        const auto t1 = Clock::now();
        lat.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        if (status != expected_status) {
          ++errors[static_cast<std::size_t>(w)];
          std::lock_guard lock(error_mutex);
          if (r.first_error.empty()) r.first_error = why;
        }
      }
    });
  }
  for (auto& t : workers) t.join();
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  stop = true;
  sampler.join();
  std::vector<double> all;
  for (auto& l : latencies) all.insert(all.end(), l.begin(), l.end());
  for (auto e : errors) r.errors += e;
  const magcal::test::LatencySummary latency = magcal::test::summarize(std::move(all));
  r.requests = static_cast<long>(latency.count);
  r.p50_ms = latency.p50_ms;
  r.p99_ms = latency.p99_ms;
  r.max_ms = latency.max_ms;
  r.max_rss_kib = max_rss;
  for (long pid : pids) r.peak_rss_kib.push_back(proc_kib(pid, "VmHWM").value_or(0));
  return r;
}

void print(const PhaseResult& r, const Config& cfg) {
  const double rate = r.seconds > 0 ? static_cast<double>(r.requests) / r.seconds : 0;
  std::printf(
      "%-7s conns=%d  %7ld req in %5.1f s  %9.1f req/s  p50 %7.2f ms  p99 %7.2f ms  max %8.2f ms  "
      "errors %ld\n",
      r.name.c_str(), cfg.connections, r.requests, r.seconds, rate, r.p50_ms, r.p99_ms, r.max_ms,
      r.errors);
  for (std::size_t p = 0; p < r.max_rss_kib.size(); ++p) {
    std::printf("        magcald %zu RSS max %.1f MB (peak since start %.1f MB)\n", p,
                static_cast<double>(r.max_rss_kib[p]) / 1024.0,
                static_cast<double>(r.peak_rss_kib[p]) / 1024.0);
  }
  if (!r.first_error.empty()) std::printf("        first error: %s\n", r.first_error.c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  auto parsed = parse_args(argc, argv);
  if (!parsed) {
    usage();
    return 2;
  }
  const Config cfg = *parsed;

  std::vector<std::unique_ptr<magcal::test::TestServer>> own;
  std::vector<Target> targets;
  std::vector<long> pids;
  if (cfg.pid > 0) pids.push_back(cfg.pid);
  std::unique_ptr<magcal::test::PgCluster> cluster;
  if (cfg.url.empty()) {
    magcal::test::ServerOptions o;
    o.capture_stderr = false;
    o.args = cfg.server_args;
    int servers = 1;
    if (cfg.postgres) {
      std::string error;
      cluster = magcal::test::PgCluster::start(&error);
      std::optional<std::string> uri = cluster ? cluster->new_database_uri(&error) : std::nullopt;
      if (!uri) {
        std::fprintf(stderr, "bench_load: no PostgreSQL: %s\n", error.c_str());
        return 1;
      }
      o.pass_db = false;
      o.args.insert(o.args.begin(), {"--db", *uri});
      servers = cfg.replicas;
      std::printf("PostgreSQL 15 on 127.0.0.1:%d (fsync=on), %d replicas\n", cluster->port(),
                  servers);
    }
    for (int k = 0; k < servers; ++k) {
      own.push_back(std::make_unique<magcal::test::TestServer>(o));
      std::string error;
      if (!own.back()->start(&error)) {
        std::fprintf(stderr, "bench_load: %s\n", error.c_str());
        return 1;
      }
      targets.push_back({own.back()->host(), own.back()->port()});
      pids.push_back(own.back()->pid());
      std::printf("magcald %s (pid %d%s)\n", own.back()->base_url().c_str(),
                  static_cast<int>(own.back()->pid()),
                  cfg.postgres ? "" : (", db " + own.back()->db_path().string()).c_str());
    }
  } else {
    const std::string prefix = "http://";
    std::string hp = cfg.url.rfind(prefix, 0) == 0 ? cfg.url.substr(prefix.size()) : cfg.url;
    if (auto slash = hp.find('/'); slash != std::string::npos) hp.resize(slash);
    auto colon = hp.rfind(':');
    targets.push_back(
        {hp.substr(0, colon), colon == std::string::npos ? 80 : std::atoi(hp.c_str() + colon + 1)});
  }
  const double upload_target =
      cfg.postgres ? kPostgresTargetUploadsPerSecond : kTargetUploadsPerSecond;
  const double fetch_target =
      cfg.postgres ? kPostgresTargetFetchesPerSecond : kTargetFetchesPerSecond;
  std::printf(
      "bench_load: %d connections, %.0f s per phase, %d samples per upload, %d devices, %u cores\n",
      cfg.connections, cfg.seconds, cfg.samples, cfg.devices, std::thread::hardware_concurrency());

  std::vector<std::string> bodies;
  for (int i = 0; i < kDistinctBodies; ++i)
    bodies.push_back(upload_body(cfg.samples, 1000u + static_cast<unsigned>(i)));
  std::printf("upload body: %zu bytes\n", bodies[0].size());
  auto device = [&](long k) { return "load-" + std::to_string(k % cfg.devices); };

  bool ok = true;
  std::vector<PhaseResult> results;
  const bool do_upload = cfg.phases.find("upload") != std::string::npos;
  const bool do_fetch = cfg.phases.find("fetch") != std::string::npos;
  const bool do_fit = cfg.phases.find("fit") != std::string::npos;

  if (!do_upload && do_fetch) {
    // Fetch only: make sure every device has a calibration.
    httplib::Client c = make_client(targets.front());
    for (int d = 0; d < cfg.devices; ++d)
      c.Post("/v1/devices/" + device(d) + "/batches",
             bodies[static_cast<std::size_t>(d % kDistinctBodies)], "application/json");
  }
  if (do_upload) {
    const Cost before = read_cost(pids, cluster.get());
    auto r =
        run_phase("upload", cfg, cfg.rate, targets, pids, 201,
                  [&](httplib::Client& c, int w, long i, std::string* why) {
                    auto res = c.Post("/v1/devices/" + device(w + i * cfg.connections) + "/batches",
                                      bodies[static_cast<std::size_t>((w + i) % kDistinctBodies)],
                                      "application/json");
                    if (!res) {
                      *why = "transport: " + httplib::to_string(res.error());
                      return -1;
                    }
                    if (res->status != 201)
                      *why = "HTTP " + std::to_string(res->status) + " " + res->body.substr(0, 200);
                    return res->status;
                  });
    print(r, cfg);
    print_cost(before, r.requests, pids, cluster.get());
    const double rate = static_cast<double>(r.requests) / r.seconds;
    // Open loop: the offered rate must be carried (2 % slack for the schedule's ramp and tail),
    // and the p99 is judged; closed loop: throughput only (Little's law, see the header).
    const bool open_loop = cfg.rate > 0;
    const double needed = open_loop ? std::min(upload_target, 0.98 * cfg.rate) : upload_target;
    ok = ok && r.errors == 0 && rate >= needed && (!open_loop || r.p99_ms < kTargetP99Ms);
    results.push_back(r);
  }
  if (do_fit) {
    // Diagnostic, not a target: the same bodies through the stateless POST /v1/fit (no storage), to
    // split the upload latency into fitting and storing.
    auto r = run_phase(
        "fit", cfg, cfg.rate, targets, pids, 200,
        [&](httplib::Client& c, int w, long i, std::string* why) {
          auto res = c.Post("/v1/fit", bodies[static_cast<std::size_t>((w + i) % kDistinctBodies)],
                            "application/json");
          if (!res) {
            *why = "transport: " + httplib::to_string(res.error());
            return -1;
          }
          if (res->status != 200)
            *why = "HTTP " + std::to_string(res->status) + " " + res->body.substr(0, 200);
          return res->status;
        });
    print(r, cfg);
    results.push_back(r);
  }
  if (do_fetch) {
    // Fetches are always measured at saturation (closed loop), whatever --rate says.
    const Cost before = read_cost(pids, cluster.get());
    auto r = run_phase(
        "fetch", cfg, 0.0, targets, pids, 200,
        [&](httplib::Client& c, int w, long i, std::string* why) {
          auto res = c.Get("/v1/devices/" + device(w + i * cfg.connections) + "/calibration");
          if (!res) {
            *why = "transport: " + httplib::to_string(res.error());
            return -1;
          }
          if (res->status != 200)
            *why = "HTTP " + std::to_string(res->status) + " " + res->body.substr(0, 200);
          return res->status;
        });
    print(r, cfg);
    print_cost(before, r.requests, pids, cluster.get());
    const double rate = static_cast<double>(r.requests) / r.seconds;
    ok = ok && r.errors == 0 && rate >= fetch_target && r.p99_ms < kTargetP99Ms;
    results.push_back(r);
  }
  for (std::size_t p = 0; p < pids.size(); ++p) {
    long peak = 0;
    for (const auto& r : results) peak = std::max({peak, r.peak_rss_kib[p], r.max_rss_kib[p]});
    std::printf("magcald %zu peak RSS (VmHWM): %.1f MB  (target <= %.0f MB)\n", p,
                static_cast<double>(peak) / 1024.0, kTargetRssMb);
    ok = ok && static_cast<double>(peak) / 1024.0 <= kTargetRssMb;
  }
  if (cluster) {
    const std::vector<long> processes = server_processes(*cluster);
    long pss = 0;
    for (long pid : processes) pss += proc_kib_smaps(pid);
    std::printf("PostgreSQL: %zu processes, Pss total %.1f MB\n", processes.size(),
                static_cast<double>(pss) / 1024.0);
  }
  std::printf("targets: >= %.0f uploads/s, >= %.0f fetches/s, p99 < %.0f ms, RSS <= %.0f MB: %s\n",
              upload_target, fetch_target, kTargetP99Ms, kTargetRssMb, ok ? "met" : "NOT met");
  for (auto& server : own) {
    auto status = server->stop();
    if (status && !(status->exited && status->code == 0))
      std::printf("magcald ended with %s\n", status->describe().c_str());
  }
  return cfg.check && !ok ? 1 : 0;
}
