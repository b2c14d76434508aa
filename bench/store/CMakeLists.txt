add_executable(store_bench store_bench.cpp)
target_link_libraries(store_bench PRIVATE geneatlas::store benchmark::benchmark)
add_executable(store_ingest_accuracy ingest_accuracy.cpp)
target_link_libraries(store_ingest_accuracy PRIVATE geneatlas::store geneatlas::phantom)
