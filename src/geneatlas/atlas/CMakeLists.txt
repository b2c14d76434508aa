# The default atlas set in data/atlas/ is compiled into the library.
file(GLOB default_atlas_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/data/atlas/*.json)
list(SORT default_atlas_files)
set(embedded_source ${CMAKE_CURRENT_BINARY_DIR}/embedded_atlas_files.cpp)
add_custom_command(
  OUTPUT ${embedded_source}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${embedded_source} -DNAMESPACE=geneatlas::atlas -DHEADER=geneatlas/atlas/embedded.h
          -DFUNCTION=embedded_atlas_files "-DFILES=${default_atlas_files}"
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  DEPENDS ${default_atlas_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  COMMENT "Embedding the default atlas set"
  VERBATIM)

geneatlas_add_module(atlas
  SOURCES atlas.cpp json_input.cpp subdivided.cpp embedded.cpp ${embedded_source}
  DEPS geneatlas::subdiv nlohmann_json::nlohmann_json)
