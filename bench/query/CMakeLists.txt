add_executable(query_bench query_bench.cpp synthetic_section.cpp)
target_link_libraries(query_bench PRIVATE geneatlas::query benchmark::benchmark)
target_compile_options(query_bench PRIVATE -Wall -Wextra)
