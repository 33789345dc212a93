# export/ — calibrations rendered in the formats firmware and libraries load (magcal/export.hpp).
# Plain std:: types at the boundary; depends on fit/'s public types only (no Eigen, no HTTP).
add_library(magcal_export
  src/export.cpp
  src/orientation.cpp
  src/text.cpp
  src/tar.cpp
  src/suit.cpp
  src/target_ardupilot.cpp
  src/target_px4.cpp
  src/target_fusion.cpp
  src/target_matlab.cpp
  src/target_slimevr.cpp
  src/target_betaflight.cpp
  src/target_inav.cpp
  src/target_json.cpp
)
target_include_directories(magcal_export PUBLIC include)
target_link_libraries(magcal_export PUBLIC magcal_fit PRIVATE nlohmann_json::nlohmann_json)
