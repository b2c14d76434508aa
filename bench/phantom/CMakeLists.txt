# The phantom benchmark uses the brain-sized ellipse test atlas (and the default section
# when the build embeds one).
add_executable(phantom_bench phantom_bench.cpp ${PROJECT_SOURCE_DIR}/tests/phantom/ellipse_atlas.cpp)
target_include_directories(phantom_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/phantom)
target_link_libraries(phantom_bench PRIVATE geneatlas::phantom benchmark::benchmark)
# Measurements of the real Allen images and of phantoms drawn like them (docs/phantoms.md).
add_executable(phantom_real_calibration real_calibration.cpp ish_measure.cpp ${PROJECT_SOURCE_DIR}/tests/phantom/ellipse_atlas.cpp)
target_include_directories(phantom_real_calibration PRIVATE ${PROJECT_SOURCE_DIR}/tests/phantom)
target_link_libraries(phantom_real_calibration PRIVATE geneatlas::phantom)
# The anatomy in the real section's unstained tissue, as the interior fit term reads it.
add_executable(phantom_anatomy_calibration anatomy_calibration.cpp)
target_link_libraries(phantom_anatomy_calibration PRIVATE geneatlas::fit)
target_compile_definitions(phantom_anatomy_calibration PRIVATE GENEATLAS_SHARED_DATA_DIR="${GENEATLAS_SHARED_DATA_DIR}")
