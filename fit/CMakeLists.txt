# fit/ — the calibration engine. Eigen inside, plain std:: types at the boundary (magcal/fit.hpp).
add_library(magcal_fit
  src/drift.cpp
  src/placeholder.cpp
)
target_include_directories(magcal_fit PUBLIC include)
target_link_libraries(magcal_fit PRIVATE Eigen3::Eigen)
