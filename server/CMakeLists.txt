# saltus_server: the daemon (HTTP API, job queue, workers).
file(GLOB SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(saltus_server STATIC ${SERVER_SOURCES})
target_include_directories(saltus_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(saltus_server
  PUBLIC saltus_storage PkgConfig::HTTPLIB valijson Threads::Threads
  PRIVATE saltus_warnings)
