#include "storage_test_support.hpp"

#include <libpq-fe.h>

#include <fstream>
#include <sstream>

#include "magcal/pg_cluster.hpp"

namespace magcal::storage::testing {
namespace {

class RawSqlite final : public RawBackend {
 public:
  explicit RawSqlite(const std::string& path) : raw_(path) {
    raw_.exec("PRAGMA foreign_keys = ON");
  }
  bool exec(const std::string& sql, std::string* error) override {
    const bool ok = raw_.exec(sql) == SQLITE_OK;
    if (!ok && error) *error = sqlite3_errmsg(raw_.db);
    return ok;
  }
  int64_t scalar(const std::string& sql) override { return raw_.scalar(sql); }

 private:
  RawDb raw_;
};

class RawPostgres final : public RawBackend {
 public:
  explicit RawPostgres(const std::string& uri) : connection_(PQconnectdb(uri.c_str())) {
    if (PQstatus(connection_) != CONNECTION_OK) {
      ADD_FAILURE() << "raw connect failed: " << PQerrorMessage(connection_);
    }
  }
  ~RawPostgres() override { PQfinish(connection_); }
  bool exec(const std::string& sql, std::string* error) override {
    PGresult* result = PQexec(connection_, sql.c_str());
    const ExecStatusType status = PQresultStatus(result);
    const bool ok = status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK;
    if (!ok && error) *error = PQresultErrorMessage(result);
    PQclear(result);
    return ok;
  }
  int64_t scalar(const std::string& sql) override {
    PGresult* result = PQexec(connection_, sql.c_str());
    int64_t value = -1;
    if (PQresultStatus(result) == PGRES_TUPLES_OK && PQntuples(result) > 0) {
      value = std::stoll(PQgetvalue(result, 0, 0));
    } else {
      ADD_FAILURE() << sql << ": " << PQresultErrorMessage(result);
    }
    PQclear(result);
    return value;
  }

 private:
  PGconn* connection_;
};

}  // namespace

std::string backend_name(const ::testing::TestParamInfo<Backend>& info) {
  return info.param == Backend::sqlite ? "Sqlite" : "Postgres";
}

void PrintTo(Backend backend, std::ostream* out) {
  *out << (backend == Backend::sqlite ? "sqlite" : "postgres");
}

void StorageFixture::set_up(Backend backend) {
  backend_ = backend;
  std::string pattern = (std::filesystem::temp_directory_path() / "magcal-storage-XXXXXX").string();
  ASSERT_NE(mkdtemp(pattern.data()), nullptr);
  dir_ = pattern;
  location_ = db_path();
  if (backend == Backend::sqlite) return;
  std::string error;
  std::optional<std::string> uri = test::PgCluster::shared_database_uri(&error);
  if (!uri && test::PgCluster::not_installed(error)) GTEST_SKIP() << error;
  ASSERT_TRUE(uri) << error;
  location_ = *uri;
}

void StorageFixture::tear_down() {
  std::error_code ignored;
  std::filesystem::remove_all(dir_, ignored);
}

std::unique_ptr<Database> StorageFixture::open_db(OpenOptions options) {
  options.path = location_;
  Result<std::unique_ptr<Database>> opened = Database::open(options);
  EXPECT_TRUE(opened.ok()) << opened.status.message;
  return opened.ok() ? std::move(*opened.value) : nullptr;
}

std::unique_ptr<RawBackend> StorageFixture::raw() {
  if (is_sqlite()) return std::make_unique<RawSqlite>(location_);
  return std::make_unique<RawPostgres>(location_);
}

NewBatch make_batch(const std::string& device_id, int64_t recorded_at_us, size_t samples) {
  NewBatch batch;
  batch.device_id = device_id;
  batch.recorded_at_us = recorded_at_us;
  batch.unit = "uT";
  batch.source_format = "json";
  batch.meta_json = R"({"note":"test"})";
  for (size_t i = 0; i < samples; ++i) {
    const double v = static_cast<double>(i);
    batch.samples.push_back({v, -v, v * 0.5});
  }
  return batch;
}

NewCalibration make_calibration(bool accepted, double rmse) {
  NewCalibration calibration;
  calibration.accepted = accepted;
  calibration.model = "full";
  calibration.rmse = rmse;
  calibration.reasons_json = accepted ? "[]" : R"(["insufficient_coverage"])";
  calibration.calibration_json = R"({"model":"full"})";
  return calibration;
}

std::string read_bytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << file.rdbuf();
  return bytes.str();
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file << bytes;
}

RawDb::RawDb(const std::string& path, int flags) {
  if (sqlite3_open_v2(path.c_str(), &db, flags, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "raw open failed: " << sqlite3_errmsg(db);
  }
  sqlite3_busy_timeout(db, 5000);
}

RawDb::~RawDb() { sqlite3_close(db); }

int64_t RawDb::scalar(const std::string& sql) {
  sqlite3_stmt* statement = nullptr;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &statement, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << sql << ": " << sqlite3_errmsg(db);
    return -1;
  }
  int64_t value = -1;
  if (sqlite3_step(statement) == SQLITE_ROW) value = sqlite3_column_int64(statement, 0);
  sqlite3_finalize(statement);
  return value;
}

int RawDb::exec(const std::string& sql) {
  return sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr);
}

}  // namespace magcal::storage::testing
