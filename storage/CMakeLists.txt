# storage/ — SQLite persistence (magcal/storage.hpp). No HTTP, no Eigen.
add_library(magcal_storage
  src/backup.cpp
  src/checkpointer.cpp
  src/codec.cpp
  src/database.cpp
  src/reader_pool.cpp
  src/schema.cpp
  src/sqlite_connection.cpp
  src/writer.cpp)
target_include_directories(magcal_storage PUBLIC include PRIVATE src)
target_link_libraries(magcal_storage PUBLIC SQLite::SQLite3 Threads::Threads)
target_compile_features(magcal_storage PUBLIC cxx_std_20)
