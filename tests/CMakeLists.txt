find_package(GTest REQUIRED)
include(GoogleTest)

# Paths to the project's test data and the read-only shared reference data (beside the
# checkout; a git worktree elsewhere sets -DGENEATLAS_SHARED_DATA_DIR=...).
set(GENEATLAS_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "The shared reference data (../shared/data)")
configure_file(test_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/geneatlas_test_config.h @ONLY)
add_library(geneatlas_test_config INTERFACE)
target_include_directories(geneatlas_test_config INTERFACE ${CMAKE_CURRENT_BINARY_DIR}/generated ${CMAKE_CURRENT_SOURCE_DIR})

# Named test shapes shared by the module tests.
add_library(geneatlas_test_shapes STATIC support/shapes.cpp)
target_link_libraries(geneatlas_test_shapes PUBLIC geneatlas::atlas geneatlas_test_config)

foreach(module IN LISTS GENEATLAS_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/apps/CMakeLists.txt)
  add_subdirectory(apps)
endif()
if(TARGET geneatlas_python)
  add_subdirectory(python)
endif()
