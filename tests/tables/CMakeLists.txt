# On the small demo database (CTest fixture demo_database of tests/store), read-only.
add_executable(tables_region_table_test region_table_test.cpp)
target_link_libraries(tables_region_table_test PRIVATE geneatlas::tables geneatlas::query GTest::gtest_main)
target_compile_options(tables_region_table_test PRIVATE -Wall -Wextra)
target_compile_definitions(tables_region_table_test PRIVATE
                           GENEATLAS_DEMO_DB="${PROJECT_BINARY_DIR}/tests/store/demo_small/demo.db")
gtest_discover_tests(tables_region_table_test DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED demo_database)
