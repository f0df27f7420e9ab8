# The `saltus` executable (CLI11 subcommands).
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(saltus ${CLI_SOURCES})
target_link_libraries(saltus PRIVATE saltus_server CLI11::CLI11 saltus_warnings)
