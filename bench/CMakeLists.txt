# Benchmarks (not tests): throughput, time-to-solution, memory, speed against error.
# Results and the commands that produce them are written under bench/results/.
file(GLOB BENCH_PROGRAMS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(source ${BENCH_PROGRAMS})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE saltus_storage saltus_warnings)
endforeach()
