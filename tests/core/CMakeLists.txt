geneatlas_add_test(core_input_test SOURCES file_input_test.cpp text_test.cpp DEPS geneatlas::core)
