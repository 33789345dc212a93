// Shared fixtures for storage tests.
//
// The storage contract (magcal/storage.hpp) is checked against both backends: contract tests are
// TEST_P on StorageTest and run once on a SQLite file in a fresh temp folder and once on a fresh
// schema of the test run's real PostgreSQL server (magcal/pg_cluster.hpp). Tests of SQLite
// internals (file format, WAL, checkpoints, file-system faults, the process lock) use
// SqliteTest. RawBackend gives raw SQL access for checks the public API deliberately does not
// offer.
#pragma once

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "magcal/storage.hpp"

namespace magcal::storage::testing {

enum class Backend { sqlite, postgres };
std::string backend_name(const ::testing::TestParamInfo<Backend>& info);
// How gtest (and so ctest's test list) prints a Backend parameter.
void PrintTo(Backend backend, std::ostream* out);

// One raw connection to the backend under test (SQLite: foreign_keys on; PostgreSQL: the test's
// schema). exec() returns true on success; *error says why not.
class RawBackend {
 public:
  virtual ~RawBackend() = default;
  virtual bool exec(const std::string& sql, std::string* error = nullptr) = 0;
  virtual int64_t scalar(const std::string& sql) = 0;  // -1 (and a test failure) on error
};

class StorageFixture {
 protected:
  // Creates the temp folder; for PostgreSQL also a fresh schema (skips when PostgreSQL is not
  // installed, fails when it is but no server could be had).
  void set_up(Backend backend);
  void tear_down();

  Backend backend() const { return backend_; }
  bool is_sqlite() const { return backend_ == Backend::sqlite; }
  // What Database::open is given: the SQLite file or the PostgreSQL URI.
  const std::string& location() const { return location_; }
  std::string db_path() const { return (dir_ / "data" / "magcal.db").string(); }
  const std::filesystem::path& dir() const { return dir_; }

  // Opens location() (asserting success) with the given options.
  std::unique_ptr<Database> open_db(OpenOptions options = {});
  std::unique_ptr<RawBackend> raw();

 private:
  Backend backend_ = Backend::sqlite;
  std::filesystem::path dir_;
  std::string location_;
};

class StorageTest : public ::testing::TestWithParam<Backend>, protected StorageFixture {
 protected:
  void SetUp() override { set_up(GetParam()); }
  void TearDown() override { tear_down(); }
};

class SqliteTest : public ::testing::Test, protected StorageFixture {
 protected:
  void SetUp() override { set_up(Backend::sqlite); }
  void TearDown() override { tear_down(); }
};

// Registers a StorageTest-derived suite for both backends.
#define MAGCAL_BOTH_BACKENDS(Suite)                                                          \
  INSTANTIATE_TEST_SUITE_P(Backends, Suite,                                                  \
                           ::testing::Values(::magcal::storage::testing::Backend::sqlite,    \
                                             ::magcal::storage::testing::Backend::postgres), \
                           ::magcal::storage::testing::backend_name)

NewBatch make_batch(const std::string& device_id, int64_t recorded_at_us, size_t samples = 20);
NewCalibration make_calibration(bool accepted, double rmse = 0.5);

std::string read_bytes(const std::string& path);
void write_bytes(const std::string& path, const std::string& bytes);

// Raw SQLite for assertions (opened without magcal's pragmas unless you run them).
struct RawDb {
  explicit RawDb(const std::string& path, int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  ~RawDb();
  int64_t scalar(const std::string& sql);
  int exec(const std::string& sql);  // returns the sqlite3_exec code
  sqlite3* db = nullptr;
};

}  // namespace magcal::storage::testing
