# saltus_solver: the physics. No files, no HTTP, no threads beyond OpenMP loops.
configure_file(version.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/version.cpp @ONLY)
# One concept per file; every .cpp here belongs to the library.
file(GLOB SOLVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(saltus_solver STATIC ${SOLVER_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/version.cpp)
target_include_directories(saltus_solver PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(saltus_solver
  PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX spdlog::spdlog nlohmann_json::nlohmann_json
  PRIVATE saltus_warnings)
