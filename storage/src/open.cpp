// open.cpp — Database::open picks the backend; names of status codes.
#include <string_view>

#include "magcal/storage.hpp"
#include "pg/pg_database.hpp"
#include "sqlite_database.hpp"

namespace magcal::storage {

bool is_postgres_uri(std::string_view path) {
  return path.starts_with("postgresql://") || path.starts_with("postgres://");
}

Result<std::unique_ptr<Database>> Database::open(const OpenOptions& options) {
  if (is_postgres_uri(options.path)) return detail::PgDatabase::open(options);
  return detail::SqliteDatabase::open(options);
}

std::string_view to_string(StatusCode code) {
  switch (code) {
    case StatusCode::ok: return "ok";
    case StatusCode::not_found: return "not_found";
    case StatusCode::conflict: return "conflict";
    case StatusCode::invalid: return "invalid";
    case StatusCode::read_only: return "read_only";
    case StatusCode::busy: return "busy";
    case StatusCode::corrupt: return "corrupt";
    case StatusCode::too_new: return "too_new";
    case StatusCode::io_error: return "io_error";
    case StatusCode::shutting_down: return "shutting_down";
  }
  return "unknown";
}

}  // namespace magcal::storage
