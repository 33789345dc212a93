# magcal_sim: seeded magnetometer simulator with known ground truth (tests and benches).
add_library(magcal_sim STATIC src/sim.cpp)
target_include_directories(magcal_sim PUBLIC include)
target_link_libraries(magcal_sim PUBLIC magcal_fit PRIVATE Eigen3::Eigen)

# magcal_test_data: where the real recordings are (magcal/test_data.hpp): tests/data first (the
# vendored, redistributable ones), then MAGCAL_SHARED_DATA_ROOT (../shared/data beside the clone).
add_library(magcal_test_data INTERFACE)
target_include_directories(magcal_test_data INTERFACE include)
target_compile_definitions(magcal_test_data INTERFACE
  MAGCAL_VENDORED_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
  MAGCAL_SHARED_DATA_DIR="${MAGCAL_SHARED_DATA_ROOT}")
