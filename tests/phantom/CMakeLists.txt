add_library(geneatlas_phantom_fixture STATIC ellipse_atlas.cpp)
target_link_libraries(geneatlas_phantom_fixture PUBLIC geneatlas::atlas)
target_include_directories(geneatlas_phantom_fixture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
geneatlas_add_test(phantom_test SOURCES phantom_test.cpp expression_test.cpp paint_test.cpp
  DEPS geneatlas::phantom geneatlas_phantom_fixture)
