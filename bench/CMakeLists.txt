# Google Benchmark programs, one folder per module: bench/<module>/CMakeLists.txt.
find_package(benchmark REQUIRED)
foreach(module IN LISTS GENEATLAS_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
