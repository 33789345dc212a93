# magcal_sim: seeded magnetometer simulator with known ground truth (tests and benches).
add_library(magcal_sim STATIC src/sim.cpp src/sim_imu.cpp)
target_include_directories(magcal_sim PUBLIC include)
target_link_libraries(magcal_sim PUBLIC magcal_fit PRIVATE Eigen3::Eigen)
