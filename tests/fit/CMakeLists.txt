# Synthetic cases with a known answer, shared with bench/fit.
add_library(geneatlas_fit_synthetic STATIC synthetic.cpp)
target_link_libraries(geneatlas_fit_synthetic PUBLIC geneatlas::fit geneatlas_test_shapes)

geneatlas_add_test(fit_energy_test SOURCES energy_test.cpp DEPS geneatlas_fit_synthetic)
geneatlas_add_test(fit_alignment_test SOURCES alignment_test.cpp DEPS geneatlas_fit_synthetic)
geneatlas_add_test(fit_fitter_test SOURCES fitter_test.cpp DEPS geneatlas_fit_synthetic)
geneatlas_add_test(fit_from_image_test SOURCES from_image_test.cpp DEPS geneatlas_fit_synthetic)
geneatlas_add_test(fit_interior_test SOURCES interior_test.cpp DEPS geneatlas_fit_synthetic)
