cmake_minimum_required(VERSION 3.25)
project(geneatlas VERSION 0.1.0 LANGUAGES C CXX)  # C: for MPI's C API (find_package(MPI COMPONENTS C))

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GENEATLAS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GENEATLAS_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(GENEATLAS_BUILD_PYTHON "Build the Python module (python/, pybind11)" ON)
if(GENEATLAS_BUILD_PYTHON)
  # The Python module links the static module libraries into a shared object.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(fmt REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)

include(cmake/GeneatlasModule.cmake)

# Modules, lowest layer first (docs/ARCHITECTURE.md). A module folder that does not
# exist yet is skipped, so layers can land one at a time.
set(GENEATLAS_MODULES core mesh subdiv atlas viz builder image phantom fit store pipeline query server tables)
foreach(module IN LISTS GENEATLAS_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/geneatlas/${module}/CMakeLists.txt)
    add_subdirectory(src/geneatlas/${module})
  endif()
endforeach()

add_subdirectory(apps/geneatlas)
if(GENEATLAS_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(GENEATLAS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GENEATLAS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
