# geneatlas_add_module(NAME SOURCES ... [DEPS ...])
#   Creates the static library geneatlas_<NAME> with alias geneatlas::<NAME>.
#   Headers are included as "geneatlas/<NAME>/<file>.h" from src/.
function(geneatlas_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(geneatlas_${name} STATIC ${ARG_SOURCES})
  add_library(geneatlas::${name} ALIAS geneatlas_${name})
  target_include_directories(geneatlas_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(geneatlas_${name} PUBLIC ${ARG_DEPS})
  target_compile_options(geneatlas_${name} PRIVATE -Wall -Wextra -Wpedantic)
endfunction()

# geneatlas_add_test(NAME SOURCES ... DEPS ...)
#   One GoogleTest executable, tests discovered by CTest.
function(geneatlas_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} geneatlas_test_config GTest::gtest_main GTest::gmock)
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
