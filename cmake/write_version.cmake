# Writes ${OUTPUT} from ${INPUT} with the current git commit (run at every build, so that
# the version in results and summaries names the commit that was built, not the one that
# was checked out when CMake last configured). Rewrites the file only when it changes.
execute_process(COMMAND git rev-parse --short=10 HEAD WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE SALTUS_GIT_SHA OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT SALTUS_GIT_SHA)
  set(SALTUS_GIT_SHA "unknown")
endif()
execute_process(COMMAND git status --porcelain --untracked-files=no WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE SALTUS_GIT_DIRTY OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(SALTUS_GIT_DIRTY)
  string(APPEND SALTUS_GIT_SHA ".dirty")
endif()
configure_file(${INPUT} ${OUTPUT} @ONLY)
