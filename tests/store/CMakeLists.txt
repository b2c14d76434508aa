add_library(geneatlas_store_fakes STATIC fake_processor.cpp)
target_link_libraries(geneatlas_store_fakes PUBLIC geneatlas::store geneatlas_test_shapes GTest::gtest)

geneatlas_add_test(store_counts_test SOURCES counts_test.cpp DEPS geneatlas::store)
geneatlas_add_test(store_encoding_test SOURCES encoding_test.cpp DEPS geneatlas_store_fakes)
geneatlas_add_test(store_database_test SOURCES database_test.cpp DEPS geneatlas_store_fakes SQLite::SQLite3)
geneatlas_add_test(store_ingest_test SOURCES ingest_test.cpp DEPS geneatlas_store_fakes)

# A process to SIGKILL: ingests fake images slowly with the library's engine.
add_executable(store_ingest_helper ingest_helper.cpp)
target_link_libraries(store_ingest_helper PRIVATE geneatlas_store_fakes)
geneatlas_add_test(store_kill_test SOURCES kill_test.cpp DEPS geneatlas_store_fakes)
target_compile_definitions(store_kill_test PRIVATE GENEATLAS_INGEST_HELPER="$<TARGET_FILE:store_ingest_helper>")
add_dependencies(store_kill_test store_ingest_helper)

if(TARGET geneatlas_fit AND TARGET geneatlas_image)
  geneatlas_add_test(store_processor_test SOURCES processor_test.cpp DEPS geneatlas::store geneatlas_test_shapes)
endif()
