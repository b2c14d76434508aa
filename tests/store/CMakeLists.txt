add_library(geneatlas_store_fakes STATIC store_fakes.cpp)
target_link_libraries(geneatlas_store_fakes PUBLIC geneatlas::store geneatlas_test_shapes GTest::gtest)

geneatlas_add_test(store_counts_test SOURCES counts_test.cpp DEPS geneatlas::store)
geneatlas_add_test(store_encoding_test SOURCES encoding_test.cpp DEPS geneatlas_store_fakes)
geneatlas_add_test(store_database_test SOURCES database_test.cpp DEPS geneatlas_store_fakes SQLite::SQLite3)

# The CLI on bad input: clear errors, nothing touched.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/not_a_database.txt "notes, not a database\n")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/unknown_section.csv "file,gene,section\nNpy.png,Npy,99\n")
add_test(NAME cli_ingest_refuses_a_file_that_is_not_a_database
         COMMAND geneatlas ingest --db ${CMAKE_CURRENT_BINARY_DIR}/not_a_database.txt ${CMAKE_CURRENT_BINARY_DIR}/unknown_section.csv)
set_tests_properties(cli_ingest_refuses_a_file_that_is_not_a_database PROPERTIES
                     PASS_REGULAR_EXPRESSION "not a geneatlas database")
add_test(NAME cli_ingest_refuses_an_unknown_section
         COMMAND geneatlas ingest --db ${CMAKE_CURRENT_BINARY_DIR}/cli_unknown_section.db
                 --manifest ${CMAKE_CURRENT_BINARY_DIR}/unknown_section.csv)
set_tests_properties(cli_ingest_refuses_an_unknown_section PROPERTIES PASS_REGULAR_EXPRESSION "unknown section 99")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/bad_pixel_size.csv "file,gene,section,pixel_size_um\nNpy.png,Npy,6,\nGad1.png,Gad1,6,-2\n")
add_test(NAME cli_ingest_refuses_a_bad_pixel_size_in_a_manifest
         COMMAND geneatlas ingest --db ${CMAKE_CURRENT_BINARY_DIR}/cli_bad_pixel_size.db
                 --manifest ${CMAKE_CURRENT_BINARY_DIR}/bad_pixel_size.csv)
set_tests_properties(cli_ingest_refuses_a_bad_pixel_size_in_a_manifest PROPERTIES
                     PASS_REGULAR_EXPRESSION "bad_pixel_size.csv:3: pixel size '-2' is not a number of micrometres in")
add_test(NAME cli_ingest_refuses_a_bad_pixel_size
         COMMAND geneatlas ingest --db ${CMAKE_CURRENT_BINARY_DIR}/cli_bad_pixel_size.db --pixel-size 0 Npy.png)
set_tests_properties(cli_ingest_refuses_a_bad_pixel_size PROPERTIES PASS_REGULAR_EXPRESSION "--pixel-size")

# The README's first command, small: phantoms, ingest, both queries, the report. It starts
# from an empty folder: the demo resumes an existing database (images are skipped by content
# hash), so one left by an older build would keep that build's fits and counts.
add_test(NAME cli_demo_small_fresh_folder COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_CURRENT_BINARY_DIR}/demo_small)
set_tests_properties(cli_demo_small_fresh_folder PROPERTIES FIXTURES_SETUP demo_folder)
add_test(NAME cli_demo_small
         COMMAND geneatlas demo --genes 6 --extra-genes 0 --top 3 --out ${CMAKE_CURRENT_BINARY_DIR}/demo_small)
set_tests_properties(cli_demo_small PROPERTIES PASS_REGULAR_EXPRESSION "geneatlas serve --db" TIMEOUT 900
                     FIXTURES_SETUP demo_database FIXTURES_REQUIRED demo_folder)
