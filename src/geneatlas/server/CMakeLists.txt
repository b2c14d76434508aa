# The page (web/) is compiled into the library, so `geneatlas serve` needs no other files.
find_package(PkgConfig REQUIRED)
# Debian's libcpp-httplib is the compiled (split) build: its header needs the same
# OpenSSL/zlib/brotli defines the .so was built with, which the .pc file supplies.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)

set(web_dir ${PROJECT_SOURCE_DIR}/web)
file(GLOB_RECURSE web_files CONFIGURE_DEPENDS ${web_dir}/*.html ${web_dir}/*.js ${web_dir}/*.css ${web_dir}/*.svg)
list(SORT web_files)
set(embedded_web_source ${CMAKE_CURRENT_BINARY_DIR}/embedded_web_files.cpp)
add_custom_command(
  OUTPUT ${embedded_web_source}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${embedded_web_source} -DNAMESPACE=geneatlas::server
          -DHEADER=geneatlas/server/web_assets.h -DFUNCTION=embedded_web_files
          -DBASE_DIR=${web_dir} "-DFILES=${web_files}"
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  DEPENDS ${web_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  COMMENT "Embedding the web page"
  VERBATIM)

geneatlas_add_module(server
  SOURCES section_views.cpp query_request.cpp web_assets.cpp overlay.cpp connection_gate.cpp http_server.cpp
          database_backend.cpp
          ${embedded_web_source}
  DEPS geneatlas::viz geneatlas::store geneatlas::pipeline geneatlas::query nlohmann_json::nlohmann_json fmt::fmt)
target_link_libraries(geneatlas_server PRIVATE PkgConfig::HTTPLIB Threads::Threads)
