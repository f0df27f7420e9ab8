# Benchmarks (not tests): throughput, time-to-solution, memory, speed against error.
# Results and the commands that produce them are written under bench/results/.
file(GLOB BENCH_PROGRAMS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(source ${BENCH_PROGRAMS})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE saltus_storage CLI11::CLI11 saltus_warnings)
endforeach()

# Speed against error (docs/performance.md): every shortcut against its most faithful setting.
add_executable(speed_error_report speed_error_report.cpp)
target_link_libraries(speed_error_report PRIVATE saltus_solver CLI11::CLI11 saltus_warnings)
if(SALTUS_BUILD_TESTS)
  find_program(SALTUS_BENCH_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  add_test(NAME Bench.SpeedErrorReportQuickWritesWellFormedFiles
           COMMAND ${SALTUS_BENCH_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_speed_error_report.py
                   $<TARGET_FILE:speed_error_report> ${CMAKE_CURRENT_BINARY_DIR}/speed_error_quick)
  set_tests_properties(Bench.SpeedErrorReportQuickWritesWellFormedFiles PROPERTIES
                       LABELS default TIMEOUT 600)
endif()

# Whether the first two CPUs are independent cores (bench/peer_bench.sh records it).
find_package(Threads REQUIRED)
add_executable(cpu_pair_probe cpu_pair_probe.cpp)
target_link_libraries(cpu_pair_probe PRIVATE Threads::Threads CLI11::CLI11 saltus_warnings)

# Where the loose-bed rebound loses its horizontal speed (docs/validation-splash.md).
add_executable(rebound_probe rebound_probe.cpp)
target_link_libraries(rebound_probe PRIVATE saltus_solver CLI11::CLI11 saltus_warnings)

add_executable(bed_stability_probe bed_stability_probe.cpp)
target_link_libraries(bed_stability_probe PRIVATE saltus_solver CLI11::CLI11 saltus_warnings)
