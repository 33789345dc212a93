// pg_schema.hpp — checking and migrating the PostgreSQL schema (internal).
//
// magcald keeps its tables in the connection's current schema: the first existing schema on its
// search_path (normally `public`; choose another with `options=-csearch_path%3DNAME` in the URI).
// The version lives in the table schema_version; migrations run in one transaction under a
// transaction-level advisory lock keyed on the schema's name.
#pragma once

#include "magcal/storage.hpp"
#include "pg/pg_connection.hpp"

namespace magcal::storage::detail {

// Refuses (without writing) a schema with someone else's tables (corrupt) or a newer version
// (too_new); otherwise migrates to kSchemaVersion (nothing to do when already there).
//   can fail: corrupt, too_new, invalid (no current schema), io_error / busy from the server
Status check_and_migrate_pg(PgConnection& connection);

}  // namespace magcal::storage::detail
