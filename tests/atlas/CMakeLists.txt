geneatlas_add_test(atlas_atlas_test SOURCES atlas_test.cpp DEPS geneatlas_test_shapes geneatlas::atlas)
