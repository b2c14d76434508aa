# The Python module against the CLI, on the small demo database (CTest fixture demo_database).
add_test(NAME python_module_test
         COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python_module_test PROPERTIES
                     ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;GENEATLAS_EXE=$<TARGET_FILE:geneatlas>;GENEATLAS_DEMO_DB=${PROJECT_BINARY_DIR}/tests/store/demo_small/demo.db"
                     FIXTURES_REQUIRED demo_database TIMEOUT 300)
