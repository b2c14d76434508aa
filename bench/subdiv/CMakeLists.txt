# Ours against OpenSubdiv Far; the benchmark compiles the test support it shares with
# tests/subdiv (named shapes, the OpenSubdiv reference), so it builds without the tests.
include(${PROJECT_SOURCE_DIR}/tests/subdiv/opensubdiv.cmake)
add_executable(bench_subdiv subdivision_bench.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/shapes.cpp
  ${PROJECT_SOURCE_DIR}/tests/subdiv/osd_reference.cpp)
target_include_directories(bench_subdiv PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_subdiv PRIVATE geneatlas::atlas geneatlas_opensubdiv benchmark::benchmark)
target_compile_options(bench_subdiv PRIVATE -Wall -Wextra)
