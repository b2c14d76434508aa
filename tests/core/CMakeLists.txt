geneatlas_add_test(core_input_test SOURCES file_input_test.cpp text_test.cpp DEPS geneatlas::core)
# Its own process: the malloc settings it makes are process-wide.
geneatlas_add_test(core_large_buffers_test SOURCES large_buffers_test.cpp DEPS geneatlas::core)
