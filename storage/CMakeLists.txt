# saltus_storage: HDF5 results, the SQLite job store, checkpoints, durable files.
file(GLOB STORAGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(saltus_storage STATIC ${STORAGE_SOURCES})
target_include_directories(saltus_storage PUBLIC ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(saltus_storage PUBLIC ${HDF5_DEFINITIONS})
target_link_libraries(saltus_storage
  PUBLIC saltus_solver nlohmann_json::nlohmann_json SQLite::SQLite3 ${HDF5_LIBRARIES} ${HDF5_HL_LIBRARIES}
  PRIVATE saltus_warnings)
