# Google Benchmark programs. Not run by ctest; see bench/README.md.
foreach(sub fit drift load api)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
