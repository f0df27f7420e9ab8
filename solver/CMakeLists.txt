# saltus_solver: the physics. No files, no HTTP, no threads beyond OpenMP loops.
# The version string compiled into every result file and summary ("0.1.0+<git sha>",
# ".dirty" with uncommitted changes), refreshed at every build (cmake/write_version.cmake).
add_custom_target(saltus_version_file
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/version.cpp.in
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/version.cpp -DPROJECT_VERSION=${PROJECT_VERSION}
          -P ${PROJECT_SOURCE_DIR}/cmake/write_version.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/version.cpp
  COMMENT "Version string")
# One concept per file; every .cpp here belongs to the library.
file(GLOB SOLVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(saltus_solver STATIC ${SOLVER_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/version.cpp)
add_dependencies(saltus_solver saltus_version_file)
target_include_directories(saltus_solver PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(saltus_solver
  PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX spdlog::spdlog nlohmann_json::nlohmann_json
  PRIVATE saltus_warnings)
