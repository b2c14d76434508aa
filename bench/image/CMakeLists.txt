# The synthetic sections come from the image tests; build them here when tests are off.
if(NOT TARGET geneatlas_image_synthetic)
  add_library(geneatlas_image_synthetic STATIC ${PROJECT_SOURCE_DIR}/tests/image/synthetic_section.cpp
                                               ${PROJECT_SOURCE_DIR}/tests/image/truth.cpp)
  target_link_libraries(geneatlas_image_synthetic PUBLIC geneatlas::image)
  target_include_directories(geneatlas_image_synthetic PUBLIC ${PROJECT_SOURCE_DIR}/tests/image)
endif()
add_executable(image_bench image_bench.cpp)
target_link_libraries(image_bench PRIVATE geneatlas_image_synthetic benchmark::benchmark)
target_compile_definitions(image_bench PRIVATE GENEATLAS_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# Phantom scoring, shared with tests/image; built here too when tests are off.
if(NOT TARGET geneatlas_image_phantom_score)
  add_library(geneatlas_image_phantom_score STATIC ${PROJECT_SOURCE_DIR}/tests/image/phantom_score.cpp)
  target_link_libraries(geneatlas_image_phantom_score PUBLIC geneatlas_image_synthetic geneatlas::phantom)
  target_include_directories(geneatlas_image_phantom_score PUBLIC ${PROJECT_SOURCE_DIR}/tests/image)
endif()
add_executable(image_phantom_report phantom_report.cpp)
target_link_libraries(image_phantom_report PRIVATE geneatlas_image_phantom_score)

# Real Allen ISH images against Allen's masks; the scoring is shared with tests/image.
if(NOT TARGET geneatlas_image_real_score)
  add_library(geneatlas_image_real_score STATIC ${PROJECT_SOURCE_DIR}/tests/image/real_score.cpp)
  target_link_libraries(geneatlas_image_real_score PUBLIC geneatlas::image)
  target_include_directories(geneatlas_image_real_score PUBLIC ${PROJECT_SOURCE_DIR}/tests/image)
endif()
add_executable(image_real_report real_report.cpp)
target_link_libraries(image_real_report PRIVATE geneatlas_image_real_score geneatlas::fit)
target_compile_definitions(image_real_report PRIVATE
  GENEATLAS_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
