# Test suites, one executable per library, discovered into CTest one test per case.
# Labels, one per test:
#   default     the quick tests (each under 10 s on 2 cores): `ctest -L default`
#   slow        tests over 10 s on 2 cores, listed in SALTUS_SLOW_TESTS below; scripts/test.sh
#               and CI run them with the default ones (`ctest -LE validation`)
#   validation  long physics validation runs (tests/validation); scripts/test.sh runs them
#               only with SALTUS_VALIDATION=1 (.ci/run sets it)
#   container   builds the image and runs it (tests/container, minutes); scripts/test.sh
#               excludes it, .ci/run runs it as its own step
#   slurm       the Slurm backend against scripts/slurm_local.sh's cluster (tests/slurm, ~2
#               min, skipped without a cluster); scripts/test.sh excludes it, .ci/run starts
#               the cluster and runs it as its own step
include(GoogleTest)
find_program(SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)

# The gtest cases that take about 10 s or more on 2 cores (CPU seconds of the test and its
# child processes, two tests at a time): they get the label "slow" instead of "default". A
# name that no longer exists matches nothing; add a test here once it passes 10 s.
set(SALTUS_SLOW_TESTS
  EndToEnd.SaltationJobPoolsTheTablesOfCalibrationJobsItNames
  ImpactorSpin.TopspinRaisesTheRestitutionOfASplash
  JobEstimate.ACalibrationsImpactsEndWithinTheirEstimatedLength
  PairKernel.VectorPathEndsInTheScalarLoopsStateBitForBit
  BedWear.AWornBedEjectsFewerGrains
  RunCommand.MergeCalibrationsPoolsTwoJobsIntoATableASaltationRunUses
  SplashFunctionSaltation.UncertaintyRunsReportTheSpreadOverBootstrapTables
  SaltationResume.*
)

# Extra arguments after the label are test properties of every discovered test (e.g. TIMEOUT).
function(saltus_test_suite name folder library label)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${library} GTest::gtest GTest::gtest_main GTest::gmock saltus_warnings)
  target_compile_definitions(${name} PRIVATE
    SALTUS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SALTUS_PYTHON="${SYSTEM_PYTHON}")
  if(TARGET saltus)
    target_compile_definitions(${name} PRIVATE SALTUS_BINARY="$<TARGET_FILE:saltus>")
    add_dependencies(${name} saltus)
  endif()
  if(label STREQUAL "default" AND SALTUS_SLOW_TESTS)
    # Two discoveries of one executable: the slow cases, then all the others.
    list(JOIN SALTUS_SLOW_TESTS ":" slow_filter)
    gtest_discover_tests(${name} TEST_FILTER "${slow_filter}"
                         PROPERTIES LABELS slow ${ARGN} DISCOVERY_TIMEOUT 60)
    gtest_discover_tests(${name} TEST_FILTER "-${slow_filter}"
                         PROPERTIES LABELS default ${ARGN} DISCOVERY_TIMEOUT 60)
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} ${ARGN} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

saltus_test_suite(saltus_solver_tests solver saltus_solver default)
if(SALTUS_SOLVER_ONLY)
  return()
endif()
saltus_test_suite(saltus_storage_tests storage saltus_storage default)
saltus_test_suite(saltus_server_tests server saltus_server default)
saltus_test_suite(saltus_cli_tests cli saltus_server default)
# The Slurm backend against the cluster of scripts/slurm_local.sh (skipped without one): label
# `slurm`, run by .ci/run after starting the cluster; one at a time, the node has 2 CPUs.
saltus_test_suite(saltus_slurm_tests slurm saltus_server slurm RUN_SERIAL TRUE TIMEOUT 300)
# The progress bar belongs to the `saltus` executable, not to a library: compiled in here too.
if(TARGET saltus_cli_tests)
  target_sources(saltus_cli_tests PRIVATE ${PROJECT_SOURCE_DIR}/cli/progress_bar.cpp)
endif()
# Each validation run uses both cores (numerics.threads 2): one at a time, 45 min at most.
saltus_test_suite(saltus_validation_tests validation saltus_server validation
                  TIMEOUT 2700 RUN_SERIAL TRUE)

add_test(NAME Foundation.PackageListMatchesDockerfile
         COMMAND ${SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/foundation/package_list_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Foundation.PackageListMatchesDockerfile PROPERTIES LABELS default)

add_test(NAME Foundation.IncludesPointDownTheLayers
         COMMAND ${SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/foundation/solver_layers_test.py ${PROJECT_SOURCE_DIR} --self-test)
set_tests_properties(Foundation.IncludesPointDownTheLayers PROPERTIES LABELS default)

# README.md and docs/: configuration.md generated from the schema, links valid (docs/index.md).
add_test(NAME Foundation.DocsAreCurrentAndTheirLinksResolve
         COMMAND ${SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/foundation/docs_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Foundation.DocsAreCurrentAndTheirLinksResolve PROPERTIES LABELS default)

# The Python client (clients/python), installed into a fresh venv from Debian's packages
# only, against a `saltus serve` its tests start on a free 127.0.0.1 port. The reduced-grid
# Fig. 2 example runs for minutes: label slow.
if(TARGET saltus)
  add_test(NAME Python.Client
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/python/run_client_tests.sh $<TARGET_FILE:saltus>
                   ${PROJECT_SOURCE_DIR} -m "not slow")
  set_tests_properties(Python.Client PROPERTIES LABELS slow TIMEOUT 900)
  add_test(NAME Python.ExampleFig2ReducedGrid
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/python/run_client_tests.sh $<TARGET_FILE:saltus>
                   ${PROJECT_SOURCE_DIR} -m slow)
  set_tests_properties(Python.ExampleFig2ReducedGrid PROPERTIES LABELS slow TIMEOUT 1200)
endif()

# Exit 77 (skipped) only where podman cannot run; with CI=true that is a failure.
add_test(NAME Container.JobAndResultSurviveARestart
         COMMAND ${SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/container/container_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Container.JobAndResultSurviveARestart PROPERTIES
                     LABELS "container;slow" SKIP_RETURN_CODE 77 TIMEOUT 2400 RUN_SERIAL TRUE)

# ParaView's default reader opens result.xmf with every per-grain field (pvpython; ~20 s).
# Skipped (return code 77) where pvpython is absent; scripts/packages.txt role `paraview`.
if(TARGET saltus)
  add_test(NAME ParaView.DefaultReaderLoadsEveryGrainField
           COMMAND ${SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/storage/paraview_test.py
                   $<TARGET_FILE:saltus> ${PROJECT_SOURCE_DIR})
  set_tests_properties(ParaView.DefaultReaderLoadsEveryGrainField PROPERTIES
                       LABELS "paraview;slow" SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()
