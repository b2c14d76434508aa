add_library(geneatlas_server_test_atlas STATIC test_atlas.cpp fake_backend.cpp running_server.cpp)
target_link_libraries(geneatlas_server_test_atlas PUBLIC geneatlas_test_shapes geneatlas::server PkgConfig::HTTPLIB GTest::gtest)

geneatlas_add_test(server_http_test SOURCES http_server_test.cpp
                   DEPS geneatlas::server geneatlas_server_test_atlas PkgConfig::HTTPLIB)
# Bounded load on loopback: 64 slow clients and a burst of 2,000 queries (about 10 s).
geneatlas_add_test(server_load_test SOURCES load_test.cpp
                   DEPS geneatlas::server geneatlas_server_test_atlas PkgConfig::HTTPLIB)
if(TARGET geneatlas_store AND TARGET geneatlas_query)
  geneatlas_add_test(server_database_test SOURCES database_backend_test.cpp
                     DEPS geneatlas::server geneatlas_server_test_atlas PkgConfig::HTTPLIB SQLite::SQLite3)
  # On a copy of the small demo database (CTest fixture demo_database of tests/store).
  add_executable(server_demo_database_test demo_database_test.cpp)
  target_link_libraries(server_demo_database_test PRIVATE geneatlas::server PkgConfig::HTTPLIB GTest::gtest_main)
  target_compile_options(server_demo_database_test PRIVATE -Wall -Wextra)
  target_compile_definitions(server_demo_database_test PRIVATE
                             GENEATLAS_DEMO_DB="${PROJECT_BINARY_DIR}/tests/store/demo_small/demo.db")
  gtest_discover_tests(server_demo_database_test DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED demo_database)
endif()
geneatlas_add_test(server_request_test SOURCES query_request_test.cpp web_assets_test.cpp connection_gate_test.cpp
                   DEPS geneatlas::server geneatlas_server_test_atlas)

add_test(NAME server_serve_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/serve_cli_test.sh $<TARGET_FILE:geneatlas>)
set_tests_properties(server_serve_cli_test PROPERTIES TIMEOUT 60)

# The page in a real browser (Debian's chromium driven by playwright-core from npm);
# playwright-core is installed by the test itself (npm ci from the committed lock file);
# skipped (exit 77) when chromium is missing or that install fails. Both browser tests
# install into the same node_modules, so they never run at once (RESOURCE_LOCK).
add_executable(serve_fake serve_fake.cpp)
target_link_libraries(serve_fake PRIVATE geneatlas_server_test_atlas)
find_program(NODE_EXECUTABLE node)
if(NODE_EXECUTABLE)
  add_test(NAME server_browser_test
           COMMAND ${NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/page_test.mjs
                   --server $<TARGET_FILE:serve_fake>
                   --out ${CMAKE_CURRENT_BINARY_DIR}/browser_artifacts)
  set_tests_properties(server_browser_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180 RESOURCE_LOCK browser_node_modules)
  # The issue's walk-through on the small demo database (CTest fixture from tests/store).
  if(TARGET geneatlas_store AND TARGET geneatlas_query)
    add_test(NAME server_browser_demo_test
             COMMAND ${NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/page_test.mjs
                     --geneatlas $<TARGET_FILE:geneatlas> --db ${PROJECT_BINARY_DIR}/tests/store/demo_small/demo.db
                     --out ${CMAKE_CURRENT_BINARY_DIR}/browser_demo_artifacts)
    set_tests_properties(server_browser_demo_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180
                         FIXTURES_REQUIRED demo_database RESOURCE_LOCK browser_node_modules)
  endif()
endif()
