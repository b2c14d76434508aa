# Synthetic sections with known truth, shared by the image tests and bench/image.
add_library(geneatlas_image_synthetic STATIC synthetic_section.cpp truth.cpp)
target_link_libraries(geneatlas_image_synthetic PUBLIC geneatlas::image)
target_include_directories(geneatlas_image_synthetic PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

geneatlas_add_test(image_decode_test SOURCES decode_test.cpp DEPS geneatlas_image_synthetic ZLIB::ZLIB)
geneatlas_add_test(image_segmentation_test SOURCES segmentation_test.cpp DEPS geneatlas_image_synthetic)
geneatlas_add_test(image_boundary_test SOURCES boundary_test.cpp DEPS geneatlas_image_synthetic)
geneatlas_add_test(image_cells_test SOURCES cells_test.cpp DEPS geneatlas_image_synthetic)
geneatlas_add_test(image_report_test SOURCES report_test.cpp DEPS geneatlas_image_synthetic)

# Scores of an analysis against a phantom's truth, shared with bench/image.
add_library(geneatlas_image_phantom_score STATIC phantom_score.cpp)
target_link_libraries(geneatlas_image_phantom_score PUBLIC geneatlas_image_synthetic geneatlas::phantom)
target_include_directories(geneatlas_image_phantom_score PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
geneatlas_add_test(image_phantom_test SOURCES phantom_test.cpp
  DEPS geneatlas_image_phantom_score geneatlas_phantom_fixture)

# Scores against Allen's expression masks of real ISH crops, shared with bench/image.
add_library(geneatlas_image_real_score STATIC real_score.cpp)
target_link_libraries(geneatlas_image_real_score PUBLIC geneatlas::image)
target_include_directories(geneatlas_image_real_score PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
geneatlas_add_test(image_real_test SOURCES real_test.cpp DEPS geneatlas_image_real_score geneatlas_image_synthetic)
