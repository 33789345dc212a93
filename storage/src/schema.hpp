// schema.hpp — recognising, checking and migrating a magcald database file (internal).
#pragma once

#include <string>

#include "magcal/storage.hpp"
#include "sqlite_connection.hpp"

namespace magcal::storage::detail {

// Before SQLite touches the file: an existing non-empty file must begin with the SQLite header.
//   returns: ok (absent, empty or SQLite), corrupt (anything else), io_error (unreadable).
Status check_file_is_sqlite(const std::string& path);

// Sets journal_mode=WAL and synchronous=FULL on a connection (busy_timeout and foreign_keys are
// set by Connection::open).
Status configure_connection(Connection& connection);

// On the writer connection, in order: refuses a foreign application_id or a non-empty database
// without ours (corrupt), a user_version newer than kSchemaVersion (too_new), a failing
// quick_check (corrupt) — all without writing; then switches to WAL and migrates to
// kSchemaVersion in one IMMEDIATE transaction.
Status check_and_migrate(Connection& connection);

}  // namespace magcal::storage::detail
