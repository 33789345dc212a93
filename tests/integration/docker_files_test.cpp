// docker_files_test.cpp — keeps docker/ honest without a Docker engine.
//
// The image cannot be built on the development machines, so this test checks what can be checked
// from the tree: every file the Dockerfile COPYs from the context exists and is not excluded by
// .dockerignore; every folder the top-level CMakeLists.txt always builds is copied; the scripts
// it RUNs exist and are executable; it builds with the same scripts/build flags as scripts/run
// (what the tests exercise is what the image runs); the runtime stage is debian:12, non-root, with
// the database volume, port 8080, a curl HEALTHCHECK on /healthz, and no -dev packages; the
// binary it copies is the one scripts/build produces; compose.yaml points at the Dockerfile with
// the repository root as context. When the magcald binary is built, its shared libraries must come
// from packages the runtime stage installs (or their dependencies, or the base image).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
const fs::path kRoot = MAGCAL_SOURCE_DIR;

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Instruction {
  std::string op;    // upper case: FROM, RUN, COPY, …
  std::string args;  // continuation lines joined
  int stage = -1;    // index of the FROM it belongs to
};

std::vector<Instruction> parse_dockerfile(const std::string& text) {
  std::vector<Instruction> out;
  std::istringstream in(text);
  std::string line, logical;
  int stage = -1;
  auto flush = [&] {
    auto first = logical.find_first_not_of(" \t");
    if (first == std::string::npos) {
      logical.clear();
      return;
    }
    logical = logical.substr(first);
    auto space = logical.find_first_of(" \t");
    Instruction ins;
    ins.op = logical.substr(0, space);
    for (auto& c : ins.op) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    ins.args =
        space == std::string::npos ? "" : logical.substr(logical.find_first_not_of(" \t", space));
    if (ins.op == "FROM") ++stage;
    ins.stage = stage;
    out.push_back(ins);
    logical.clear();
  };
  while (std::getline(in, line)) {
    auto first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line[first] == '#')
      continue;  // comments (also inside continuations)
    if (!line.empty() && line.back() == '\\') {
      logical += line.substr(0, line.size() - 1) + " ";
      continue;
    }
    logical += line;
    flush();
  }
  flush();
  return out;
}

std::vector<std::string> words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> w;
  for (std::string x; in >> x;) w.push_back(x);
  return w;
}

class DockerFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kRoot / "docker/Dockerfile")) << kRoot;
    instructions_ = parse_dockerfile(read(kRoot / "docker/Dockerfile"));
    ASSERT_FALSE(instructions_.empty());
    for (const auto& i : instructions_) last_stage_ = std::max(last_stage_, i.stage);
  }
  std::vector<Instruction> stage(int s) const {
    std::vector<Instruction> v;
    for (const auto& i : instructions_)
      if (i.stage == s) v.push_back(i);
    return v;
  }
  std::vector<Instruction> instructions_;
  int last_stage_ = -1;
};

TEST_F(DockerFiles, MultiStageOnDebian12) {
  ASSERT_GE(last_stage_, 1) << "want a build stage and a runtime stage";
  for (const auto& i : instructions_) {
    if (i.op != "FROM") continue;
    EXPECT_EQ(words(i.args).at(0).rfind("debian:12", 0), 0u) << "FROM " << i.args;
  }
}

// .dockerignore patterns as used here: "name", "dir/", "**/*.ext". Enough to catch a copied path
// being excluded.
bool ignored(const std::string& rel, const std::vector<std::string>& patterns) {
  for (auto p : patterns) {
    if (p.empty() || p[0] == '#' || p[0] == '!') continue;
    if (p.back() == '/') p.pop_back();
    if (p.rfind("**/", 0) == 0) {
      std::string glob = p.substr(3);
      std::string re = std::regex_replace(glob, std::regex(R"(\.)"), R"(\.)");
      re = std::regex_replace(re, std::regex(R"(\*)"), "[^/]*");
      if (std::regex_search(rel, std::regex("(^|/)" + re + "$"))) return true;
      continue;
    }
    if (rel == p || rel.rfind(p + "/", 0) == 0) return true;
  }
  return false;
}

TEST_F(DockerFiles, CopiedPathsExistAndAreNotIgnored) {
  std::vector<std::string> patterns;
  {
    std::istringstream in(read(kRoot / ".dockerignore"));
    for (std::string l; std::getline(in, l);) patterns.push_back(l);
  }
  std::set<std::string> copied_dirs;
  int copies = 0;
  for (const auto& i : instructions_) {
    if (i.op != "COPY" && i.op != "ADD") continue;
    auto w = words(i.args);
    if (!w.empty() && w[0].rfind("--from=", 0) == 0) continue;  // from another stage
    std::vector<std::string> sources;
    for (const auto& x : w)
      if (x.rfind("--", 0) != 0) sources.push_back(x);
    ASSERT_GE(sources.size(), 2u) << i.op << " " << i.args;
    sources.pop_back();  // destination
    for (auto src : sources) {
      ++copies;
      if (src.size() > 1 && src.back() == '/') src.pop_back();
      EXPECT_TRUE(fs::exists(kRoot / src)) << "COPY source missing from the tree: " << src;
      EXPECT_FALSE(ignored(src, patterns)) << "COPY source excluded by .dockerignore: " << src;
      copied_dirs.insert(src);
    }
  }
  EXPECT_GT(copies, 0);
  // Every folder the top-level CMakeLists.txt always adds must be in the image's build context.
  const std::string top = read(kRoot / "CMakeLists.txt");
  std::regex sub(R"(^add_subdirectory\((\w+)\))", std::regex::multiline);
  for (auto it = std::sregex_iterator(top.begin(), top.end(), sub); it != std::sregex_iterator();
       ++it) {
    const std::string dir = (*it)[1];
    if (dir == "tests" || dir == "bench")
      continue;  // off in the image (MAGCAL_BUILD_TESTS/BENCH=OFF)
    EXPECT_TRUE(copied_dirs.count(dir))
        << "CMakeLists.txt builds " << dir << "/ but the Dockerfile does not COPY it";
  }
  EXPECT_TRUE(copied_dirs.count("CMakeLists.txt"));
  EXPECT_TRUE(copied_dirs.count("scripts"));
}

// The `scripts/build …` argument list of a text (first occurrence), e.g. "Release -DA=OFF".
std::string build_args(const std::string& text) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(R"(scripts/build"?\s+([^|&;\n)]*))"))) return "<none>";
  std::string a = m[1];
  while (!a.empty() && (a.back() == ' ' || a.back() == '\\')) a.pop_back();
  return a;
}

TEST_F(DockerFiles, RunsTheReadmeScriptsWithTheSameFlags) {
  std::set<std::string> scripts;
  std::string build_stage_runs;
  for (const auto& i : stage(0)) {
    if (i.op != "RUN") continue;
    build_stage_runs += i.args + "\n";
    std::regex script(R"(scripts/[A-Za-z0-9_.-]+)");
    for (auto it = std::sregex_iterator(i.args.begin(), i.args.end(), script);
         it != std::sregex_iterator(); ++it)
      scripts.insert(it->str());
  }
  EXPECT_TRUE(scripts.count("scripts/deps")) << "the build stage must install through scripts/deps";
  EXPECT_TRUE(scripts.count("scripts/build")) << "the build stage must build through scripts/build";
  for (const auto& s : scripts) {
    struct stat st {};
    ASSERT_EQ(::stat((kRoot / s).c_str(), &st), 0) << s << " does not exist";
    EXPECT_TRUE(st.st_mode & S_IXUSR) << s << " is not executable";
  }
  // What the README's scripts/run builds is what the image builds.
  const std::string run = read(kRoot / "scripts/run");
  const std::string run_args = build_args(run);
  // scripts/run quotes "$root/scripts/build"; compare the arguments after it.
  EXPECT_NE(run_args, "<none>") << "scripts/run no longer calls scripts/build";
  EXPECT_EQ(build_args(build_stage_runs), run_args);
  EXPECT_NE(read(kRoot / "README.md").find("scripts/run"), std::string::npos);
}

TEST_F(DockerFiles, RuntimeStageIsSmallNonRootAndHealthChecked) {
  const auto runtime = stage(last_stage_);
  std::string user, volume, expose, health, cmd, installs, copy_from, env;
  for (const auto& i : runtime) {
    if (i.op == "USER") user = i.args;
    if (i.op == "VOLUME") volume += i.args + " ";
    if (i.op == "EXPOSE") expose += i.args + " ";
    if (i.op == "HEALTHCHECK") health = i.args;
    if (i.op == "CMD" || i.op == "ENTRYPOINT") cmd += i.args + " ";
    if (i.op == "RUN" && i.args.find("apt-get install") != std::string::npos)
      installs += i.args + " ";
    if (i.op == "COPY" && i.args.rfind("--from=", 0) == 0) copy_from += i.args + "\n";
    if (i.op == "ENV") env += i.args + " ";
  }
  EXPECT_FALSE(user.empty()) << "runtime stage runs as root";
  EXPECT_NE(user, "root");
  EXPECT_NE(user.rfind("0", 0), 0u) << "USER " << user;
  EXPECT_NE(volume.find("/var/lib/magcald"), std::string::npos);
  EXPECT_NE(expose.find("8080"), std::string::npos);
  EXPECT_NE(health.find("curl"), std::string::npos);
  EXPECT_NE(health.find("/healthz"), std::string::npos);
  EXPECT_NE(health.find("8080"), std::string::npos);
  EXPECT_NE(installs.find(" curl"), std::string::npos) << "HEALTHCHECK uses curl: install it";
  EXPECT_EQ(installs.find("-dev"), std::string::npos)
      << "no -dev packages at run time: " << installs;
  EXPECT_EQ(installs.find("build-essential"), std::string::npos);
  EXPECT_NE(cmd.find("0.0.0.0:8080"), std::string::npos) << cmd;
  EXPECT_NE(cmd.find("/var/lib/magcald/"), std::string::npos) << "database on the volume: " << cmd;
  // The copied binary is scripts/build's default output for Release: build/release/server/magcald.
  EXPECT_NE(copy_from.find("build/release/server/magcald"), std::string::npos) << copy_from;
  EXPECT_NE(
      read(kRoot / "scripts/build").find("build/$(echo \"$type\" | tr '[:upper:]' '[:lower:]')"),
      std::string::npos)
      << "scripts/build changed its output folder: update the Dockerfile's COPY --from=build";
  EXPECT_NE(read(kRoot / "server/CMakeLists.txt").find("magcald"), std::string::npos);
  // The dashboard: copied from the web stage and found through the variable magcald reads.
  if (copy_from.find("web/dist") != std::string::npos) {
    std::smatch m;
    ASSERT_TRUE(std::regex_search(env, m, std::regex(R"((MAGCAL_WEB_ROOT)=(\S+))"))) << env;
    EXPECT_NE(copy_from.find(m[2].str()), std::string::npos)
        << "MAGCAL_WEB_ROOT is not where dist is copied";
    EXPECT_NE(read(kRoot / "server/main.cpp").find("MAGCAL_WEB_ROOT"), std::string::npos)
        << "magcald no longer reads MAGCAL_WEB_ROOT";
    struct stat st {};
    EXPECT_EQ(::stat((kRoot / "web/build.sh").c_str(), &st), 0);
    EXPECT_TRUE(st.st_mode & S_IXUSR) << "web/build.sh is not executable";
  }
}

TEST_F(DockerFiles, ComposeBuildsThisDockerfileFromTheRoot) {
  const std::string compose = read(kRoot / "docker/compose.yaml");
  ASSERT_FALSE(compose.empty());
  EXPECT_NE(compose.find("context: .."), std::string::npos);
  EXPECT_NE(compose.find("dockerfile: docker/Dockerfile"), std::string::npos);
  EXPECT_NE(compose.find(":/var/lib/magcald"), std::string::npos) << "the database volume";
  EXPECT_NE(compose.find(":8080"), std::string::npos);
}

#ifdef MAGCALD_BINARY_PATH
std::string shell(const std::string& cmd) {
  std::string out;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
    ::pclose(p);
  }
  return out;
}

// Each DT_NEEDED library of the built binary belongs to a package that the runtime stage installs,
// or that one of those depends on (directly or through others), or that debian:12 always has
// (libc6, libstdc++6, libgcc-s1). Uses this machine's dpkg database (Debian 12 as well).
TEST_F(DockerFiles, RuntimePackagesCoverTheBinarysLibraries) {
  const std::string binary = MAGCALD_BINARY_PATH;
  if (!fs::exists(binary)) GTEST_SKIP() << "magcald not built yet: " << binary;
  if (shell("command -v dpkg-query ldd").empty()) GTEST_SKIP() << "no dpkg-query/ldd";
  std::string installs;
  for (const auto& i : stage(last_stage_))
    if (i.op == "RUN" && i.args.find("apt-get install") != std::string::npos)
      installs += i.args + " ";
  std::set<std::string> allowed = {"libc6", "libstdc++6", "libgcc-s1"};
  // The installed packages and everything apt installs with them (Depends, transitively: libpq5
  // brings libgssapi-krb5-2, which brings libkrb5-3, ...).
  std::vector<std::string> pending;
  for (const auto& w : words(installs)) {
    if (w.empty() || w[0] == '-' || w == "apt-get" || w == "install" || w == "&&" || w == "rm" ||
        w == "update")
      continue;
    pending.push_back(w);
  }
  const std::regex name(R"((^|[,|]\s*)([a-z0-9][a-z0-9.+-]+))");
  while (!pending.empty()) {
    const std::string package = pending.back();
    pending.pop_back();
    if (!allowed.insert(package).second) continue;
    // Depends of the package: "libssl3 (>= 3.0.0), zlib1g (>= 1:1.1.4)" → names
    const std::string deps = shell("dpkg-query -W -f='${Depends}' " + package + " 2>/dev/null");
    for (auto it = std::sregex_iterator(deps.begin(), deps.end(), name);
         it != std::sregex_iterator(); ++it)
      pending.push_back((*it)[2]);
  }
  // ldd gives the path each library resolves to here ("libm.so.6 =>
  // /lib/x86_64-linux-gnu/libm.so.6"); its owner in the dpkg database is the package (a glob would
  // also match lib32 copies).
  const std::string resolved =
      shell("ldd '" + binary + "' | sed -n 's/^\\s*\\(\\S*\\) => \\(\\/\\S*\\).*/\\1 \\2/p'");
  // One dpkg -S for all paths (it scans the whole package database per call): "pkg:arch: path".
  std::vector<std::pair<std::string, std::string>> libs;  // name, path
  std::string paths;
  {
    std::istringstream in(resolved);
    for (std::string lib, path; in >> lib >> path;) {
      libs.emplace_back(lib, path);
      paths += " '" + path + "'";
    }
  }
  const int libraries = static_cast<int>(libs.size());
  // Merged /usr: a library ldd finds in /lib may be registered as /usr/lib/…; ask for both.
  for (const auto& lp : libs)
    if (lp.second.rfind("/lib", 0) == 0) paths += " '/usr" + lp.second + "'";
  std::map<std::string, std::string> owner_of;  // path → package
  {
    std::istringstream out(shell("dpkg -S" + paths + " 2>/dev/null"));
    for (std::string line; std::getline(out, line);) {
      auto sep = line.find(": ");
      if (sep == std::string::npos) continue;
      owner_of[line.substr(sep + 2)] = line.substr(0, line.find(':'));
    }
  }
  for (const auto& [lib, path] : libs) {
    std::string owner = owner_of.count(path) ? owner_of[path] : "";
    if (owner.empty() && owner_of.count("/usr" + path)) owner = owner_of["/usr" + path];
    if (owner.empty()) {
      ADD_FAILURE() << lib << " (" << path
                    << "): no Debian package owns it (built locally? not in the image)";
      continue;
    }
    EXPECT_TRUE(allowed.count(owner))
        << lib << " comes from " << owner << ", which the runtime stage does not install";
  }
  EXPECT_GT(libraries, 0);
}
// compose.replicas.yaml (PostgreSQL + replicas + nginx) can only be started with a Docker engine;
// what can rot without one is checked here: it builds this Dockerfile from the root, every flag
// of the replicas' command is one the built magcald documents in --help, the replicas' health
// check runs a program the runtime stage installs, every variable the nginx template uses is
// set for the nginx service, and every secret a service uses is declared.
TEST_F(DockerFiles, ComposeReplicasIsWiredToThisTree) {
  const std::string compose = read(kRoot / "docker/compose.replicas.yaml");
  ASSERT_FALSE(compose.empty());
  EXPECT_NE(compose.find("context: .."), std::string::npos);
  EXPECT_NE(compose.find("dockerfile: docker/Dockerfile"), std::string::npos);

  std::string help_command = MAGCALD_BINARY_PATH;
  help_command.append(" --help 2>&1");
  const std::string help = shell(help_command);
  ASSERT_FALSE(help.empty()) << "magcald --help printed nothing";
  std::smatch command;
  ASSERT_TRUE(std::regex_search(compose, command, std::regex(R"(command:\s*\[([^\]]*)\])")));
  const std::string args = command[1].str();
  int flags = 0;
  const std::regex flag(R"re("(--[a-z-]+)")re");
  for (std::sregex_iterator it(args.begin(), args.end(), flag), end; it != end; ++it, ++flags) {
    EXPECT_NE(help.find((*it)[1].str() + " "), std::string::npos)
        << (*it)[1].str() << " is not a flag magcald documents";
  }
  EXPECT_GE(flags, 2);
  EXPECT_NE(args.find("postgresql://"), std::string::npos) << "the replicas share PostgreSQL";

  std::string installs;
  for (const auto& i : stage(last_stage_))
    if (i.op == "RUN" && i.args.find("apt-get install") != std::string::npos) installs += i.args;
  std::smatch health;
  ASSERT_TRUE(std::regex_search(compose, health, std::regex(R"re(test: \["CMD", "curl")re")));
  EXPECT_NE(installs.find(" curl"), std::string::npos)
      << "the replicas' health check runs curl, which the runtime stage does not install";

  const std::string nginx_template = read(kRoot / "docker/nginx/templates/magcald.conf.template");
  ASSERT_FALSE(nginx_template.empty());
  std::set<std::string> used;
  const std::regex variable_use(R"(\$\{([A-Z_]+)\})");
  for (std::sregex_iterator it(nginx_template.begin(), nginx_template.end(), variable_use), end;
       it != end; ++it)
    used.insert((*it)[1].str());
  EXPECT_FALSE(used.empty());
  const std::string nginx_service = compose.substr(compose.find("\n  nginx:"));
  for (const std::string& variable : used)
    EXPECT_NE(nginx_service.find(variable + ":"), std::string::npos)
        << "the nginx template uses ${" << variable << "}, which compose does not set";

  // Every secret a service names (as a list entry or a `source:`) is declared at the top level.
  const size_t top_level = compose.find("\nsecrets:");
  ASSERT_NE(top_level, std::string::npos);
  const std::string services = compose.substr(0, top_level), declared = compose.substr(top_level);
  std::set<std::string> named;
  const std::regex uses[] = {std::regex(R"(source: ([a-z-]+))"),
                             std::regex(R"(secrets: \[([a-z-]+)\])")};
  for (const std::regex& use : uses)
    for (std::sregex_iterator it(services.begin(), services.end(), use), end; it != end; ++it)
      named.insert((*it)[1].str());
  EXPECT_GE(named.size(), 3u);
  for (const std::string& secret : named)
    EXPECT_NE(declared.find("\n  " + secret + ":"), std::string::npos)
        << "secret " << secret << " is used but not declared";
}
#endif

}  // namespace
