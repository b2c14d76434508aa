add_executable(pipeline_ingest_accuracy ingest_accuracy.cpp)
target_link_libraries(pipeline_ingest_accuracy PRIVATE geneatlas::pipeline geneatlas::phantom)
# Run under MPI: mpirun --oversubscribe -n 3 build/bench/pipeline/pipeline_cluster_ingest
add_executable(pipeline_cluster_ingest cluster_ingest.cpp)
target_link_libraries(pipeline_cluster_ingest PRIVATE geneatlas::pipeline geneatlas::phantom geneatlas::query
                      benchmark::benchmark)
