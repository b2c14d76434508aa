geneatlas_add_test(viz_render_test SOURCES render_test.cpp DEPS geneatlas_test_shapes geneatlas::viz)
