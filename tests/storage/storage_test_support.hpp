// Shared fixture for storage tests: a fresh temp folder per test (removed afterwards), helpers to
// build batches, and raw SQLite access for checks the public API deliberately does not offer.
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

class StorageTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  std::string db_path() const { return (dir_ / "data" / "magcal.db").string(); }
  const std::filesystem::path& dir() const { return dir_; }

  // Opens db_path() (asserting success) with the given options.
  std::unique_ptr<Database> open_db(OpenOptions options = {});

 private:
  std::filesystem::path dir_;
};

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
