add_library(geneatlas_pipeline_fakes STATIC fake_processor.cpp)
target_link_libraries(geneatlas_pipeline_fakes PUBLIC geneatlas::pipeline geneatlas_store_fakes)

geneatlas_add_test(pipeline_ingest_test SOURCES ingest_test.cpp DEPS geneatlas_pipeline_fakes)

# A process to SIGKILL: ingests fake images slowly with the library's engine.
add_executable(pipeline_ingest_helper ingest_helper.cpp)
target_link_libraries(pipeline_ingest_helper PRIVATE geneatlas_pipeline_fakes)
geneatlas_add_test(pipeline_kill_test SOURCES kill_test.cpp DEPS geneatlas_pipeline_fakes)
target_compile_definitions(pipeline_kill_test PRIVATE GENEATLAS_INGEST_HELPER="$<TARGET_FILE:pipeline_ingest_helper>")
add_dependencies(pipeline_kill_test pipeline_ingest_helper)
geneatlas_add_test(pipeline_processor_test SOURCES processor_test.cpp DEPS geneatlas::pipeline geneatlas_test_shapes)

# Re-counting after a corrected fit, on a copy of the small demo database (tests/store).
add_executable(pipeline_recount_test recount_test.cpp)
target_link_libraries(pipeline_recount_test PRIVATE geneatlas::pipeline geneatlas_test_config GTest::gtest_main)
target_compile_options(pipeline_recount_test PRIVATE -Wall -Wextra)
target_compile_definitions(pipeline_recount_test PRIVATE GENEATLAS_DEMO_DB="${PROJECT_BINARY_DIR}/tests/store/demo_small/demo.db")
gtest_discover_tests(pipeline_recount_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED demo_database)

# The real processor on a phantom against its true counts.
geneatlas_add_test(pipeline_accuracy_test SOURCES accuracy_test.cpp DEPS geneatlas::pipeline geneatlas::phantom)

# Under MPI (cluster.h): the wire format, then real runs under mpirun, 3 processes on any
# machine (--oversubscribe); CI runs as root, which OpenMPI refuses without these variables.
geneatlas_add_test(pipeline_cluster_messages_test SOURCES cluster_messages_test.cpp DEPS geneatlas_pipeline_fakes)
add_executable(pipeline_cluster_helper cluster_helper.cpp)
target_link_libraries(pipeline_cluster_helper PRIVATE geneatlas_pipeline_fakes geneatlas_test_shapes)
geneatlas_add_test(pipeline_cluster_kill_test SOURCES cluster_kill_test.cpp DEPS geneatlas_store_fakes)
target_compile_definitions(pipeline_cluster_kill_test PRIVATE GENEATLAS_MPIEXEC="${MPIEXEC_EXECUTABLE}"
                           GENEATLAS_CLUSTER_HELPER="$<TARGET_FILE:pipeline_cluster_helper>")
add_dependencies(pipeline_cluster_kill_test pipeline_cluster_helper)
set(mpi_as_root OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1)
add_test(NAME cli_ingest_under_mpi_stores_what_one_job_stores
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi_same_answers.sh $<TARGET_FILE:geneatlas> ${MPIEXEC_EXECUTABLE}
                 ${CMAKE_CURRENT_BINARY_DIR}/mpi_same_answers)
set_tests_properties(cli_ingest_under_mpi_stores_what_one_job_stores PROPERTIES
                     ENVIRONMENT "${mpi_as_root}" PASS_REGULAR_EXPRESSION "same answers" TIMEOUT 300)
