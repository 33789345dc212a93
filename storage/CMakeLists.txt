# storage/ — persistence behind magcal/storage.hpp: SQLite (default) and PostgreSQL (libpq).
# No HTTP, no Eigen.
add_library(magcal_storage
  src/backup.cpp
  src/checkpointer.cpp
  src/codec.cpp
  src/common.cpp
  src/migrate.cpp
  src/open.cpp
  src/process_lock.cpp
  src/reader_pool.cpp
  src/schema.cpp
  src/sqlite_connection.cpp
  src/sqlite_database.cpp
  src/writer.cpp
  src/pg/pg_connection.cpp
  src/pg/pg_database.cpp
  src/pg/pg_listener.cpp
  src/pg/pg_pool.cpp
  src/pg/pg_schema.cpp
  src/pg/pg_statements.cpp
  src/pg/pg_writer.cpp)
target_include_directories(magcal_storage PUBLIC include PRIVATE src)
target_link_libraries(magcal_storage PUBLIC SQLite::SQLite3 Threads::Threads PRIVATE PkgConfig::LIBPQ)
target_compile_features(magcal_storage PUBLIC cxx_std_20)
