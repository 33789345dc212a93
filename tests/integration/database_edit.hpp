// database_edit.hpp — integration tests that change magcald's SQLite file behind its back, the way
// damage or a crash leaves it: magcald stopped, the real file edited with SQLite, magcald started
// again on it.
#pragma once

#include <sqlite3.h>

#include <string>

#include "integration_support.hpp"

namespace magcal::itest {

// Runs `sql` on the SQLite file at `path`; the error text, empty on success ("no row changed" when
// the statement matched nothing, so a test cannot edit a row that is not there and pass).
inline std::string run_sql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  std::string error;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) {
    error = db ? sqlite3_errmsg(db) : "cannot open";
  } else {
    char* message = nullptr;
    if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &message) != SQLITE_OK)
      error = message ? message : "sqlite3_exec failed";
    sqlite3_free(message);
    if (error.empty() && sqlite3_changes(db) == 0) error = "no row changed";
  }
  sqlite3_close(db);
  return error;
}

class DatabaseEditTest : public ServerTest {
 protected:
  // Stops magcald, applies `sql` to its database, starts it again (on a new port) and reconnects.
  void edit_database(const std::string& sql) {
    ASSERT_TRUE(server_->stop());
    ASSERT_EQ(run_sql(server_->db_path().string(), sql), "");
    std::string error;
    ASSERT_TRUE(server_->restart(&error)) << error;
    client_ = server_->make_client();
  }
};

}  // namespace magcal::itest
