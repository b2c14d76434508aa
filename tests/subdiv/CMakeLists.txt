include(opensubdiv.cmake)

# OpenSubdiv Far as the reference Catmull-Clark (test-only dependency; the benchmark
# compiles the same source).
add_library(geneatlas_test_osd STATIC osd_reference.cpp)
target_link_libraries(geneatlas_test_osd PUBLIC geneatlas::mesh geneatlas_test_config geneatlas_opensubdiv)

geneatlas_add_test(subdiv_hierarchy_test SOURCES hierarchy_test.cpp DEPS geneatlas_test_shapes geneatlas::subdiv)
geneatlas_add_test(subdiv_opensubdiv_test SOURCES opensubdiv_test.cpp
  DEPS geneatlas_test_shapes geneatlas_test_osd geneatlas::subdiv)
geneatlas_add_test(subdiv_averaging_reference_test SOURCES averaging_reference_test.cpp
  DEPS geneatlas_test_shapes geneatlas::subdiv)
geneatlas_add_test(subdiv_curves_test SOURCES curves_test.cpp DEPS geneatlas_test_shapes geneatlas::subdiv)
geneatlas_add_test(subdiv_locate_test SOURCES locate_test.cpp DEPS geneatlas_test_shapes geneatlas::subdiv)
