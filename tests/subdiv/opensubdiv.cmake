# OpenSubdiv's CPU library as the imported target geneatlas_opensubdiv (test and
# benchmark dependency only). Debian's OpenSubdivConfig.cmake refers to static
# libraries that libosd-dev does not ship, so the library is found directly.
if(NOT TARGET geneatlas_opensubdiv)
  find_path(OPENSUBDIV_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
  find_library(OPENSUBDIV_CPU_LIBRARY osdCPU REQUIRED)
  add_library(geneatlas_opensubdiv UNKNOWN IMPORTED)
  set_target_properties(geneatlas_opensubdiv PROPERTIES
    IMPORTED_LOCATION ${OPENSUBDIV_CPU_LIBRARY}
    INTERFACE_INCLUDE_DIRECTORIES ${OPENSUBDIV_INCLUDE_DIR})
endif()
