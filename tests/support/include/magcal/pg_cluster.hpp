// magcal/pg_cluster.hpp — a private PostgreSQL 15 server for tests, started for real.
//
// What start() does, in order:
//   1. a fresh folder /tmp/magcal-pg-XXXXXX (mkdtemp), owned by the `postgres` user when we are
//      root (PostgreSQL refuses to run as root: every server command then runs through
//      `runuser -u postgres --`);
//   2. initdb into <folder>/data: UTF8, locale C, trust authentication for local connections,
//      superuser `postgres` (--no-sync: initdb's own fsync pass only protects the template files
//      against a power cut during the test run);
//   3. a free TCP port on 127.0.0.1 (bound once to port 0 and released) and the Unix socket in
//      the folder; fsync=on (durability is what the tests check); pg_ctl start -w;
//   4. the destructor (also when a test failed) stops the server with pg_ctl -m immediate and
//      removes the folder.
// Binaries: /usr/lib/postgresql/15/bin, or $MAGCAL_PG_BIN.
//
// One cluster per test run: ctest starts one (tests/support/pg_cluster_main.cpp, a fixture that
// runs before and after the tests needing it) and passes its coordinates in
// $MAGCAL_TEST_PG_CLUSTER; shared() returns that one, or — when a test binary is run by hand —
// starts a private one on first use and stops it when the process exits. Tests isolate
// themselves with a fresh schema each (new_database_uri: milliseconds, where CREATE DATABASE
// takes over a second here). Tests that stop or restart the server use a private cluster of their
// own (start()), so they never disturb the others.
#pragma once

#include <memory>
#include <optional>
#include <string>

namespace magcal::test {

class PgCluster {
 public:
  // Starts a private cluster. nullptr with *error (the failing command and its log) if
  // PostgreSQL is not installed or does not start.
  static std::unique_ptr<PgCluster> start(std::string* error);
  // The cluster shared by this test run (see above). nullptr with *error if none can be had.
  static PgCluster* shared(std::string* error);
  // Writes / reads the coordinates the ctest fixture hands to the tests ("<folder> <port>").
  std::string coordinates() const;
  static std::unique_ptr<PgCluster> attach(const std::string& coordinates, bool owned);

  // Leaves the server running when this object is destroyed (the ctest fixture's start step).
  void keep_running() { owned_ = false; }

  ~PgCluster();  // stops (pg_ctl -m immediate) and removes the folder, if this object owns them
  PgCluster(const PgCluster&) = delete;
  PgCluster& operator=(const PgCluster&) = delete;

  // A fresh empty schema in database `postgres`, and a URI whose search_path selects it:
  // postgresql://postgres@127.0.0.1:PORT/postgres?sslmode=disable&gssencmode=disable&
  //   options=-csearch_path%3D<schema>
  std::optional<std::string> new_database_uri(std::string* error);
  // The URI of the `postgres` database itself (its public schema).
  std::string base_uri() const;
  int port() const { return port_; }
  const std::string& folder() const { return folder_; }

  // pg_ctl stop -m immediate (no checkpoint: like a crash of the server) / start again on the
  // same data and port. Returns false with *error on failure.
  bool stop_immediate(std::string* error);
  bool start_again(std::string* error);
  // pg_ctl restart -m immediate.
  bool restart_immediate(std::string* error);

  // Runs `sql` (one or more statements) on `uri` as the superuser; returns the first column of
  // the first row of the last statement ("" if it returned no rows), nullopt with *error.
  static std::optional<std::string> query(const std::string& uri, const std::string& sql,
                                          std::string* error);

  // A fresh schema on the shared cluster (shared() then new_database_uri()): its URI, or nullopt
  // with *error.
  static std::optional<std::string> shared_database_uri(std::string* error);
  // Whether the *error of start(), shared() or shared_database_uri() says that PostgreSQL is not
  // installed here — tests then skip (the scripts report it, and MAGCAL_REQUIRE_ALL=1 fails it) —
  // rather than that it is installed and failed, which fails the test.
  static bool not_installed(const std::string& error);

 private:
  PgCluster(std::string folder, int port, bool owned)
      : folder_(std::move(folder)), port_(port), owned_(owned) {}
  bool pg_ctl(const std::string& action, std::string* error);

  std::string folder_;
  int port_ = 0;
  bool owned_ = false;
};

}  // namespace magcal::test
