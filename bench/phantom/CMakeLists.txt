# The phantom benchmark uses the brain-sized ellipse test atlas (and the default section
# when the build embeds one).
add_executable(phantom_bench phantom_bench.cpp ${PROJECT_SOURCE_DIR}/tests/phantom/ellipse_atlas.cpp)
target_include_directories(phantom_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/phantom)
target_link_libraries(phantom_bench PRIVATE geneatlas::phantom benchmark::benchmark)
