find_package(OpenSSL REQUIRED COMPONENTS Crypto)
set(store_sources counts.cpp encoding.cpp hash.cpp sqlite.cpp database.cpp progress.cpp ingest.cpp)
set(store_deps geneatlas::atlas SQLite::SQLite3 ZLIB::ZLIB OpenSSL::Crypto Threads::Threads)
# The real image processor needs image analysis and fitting (lower layers, merged
# separately); without them the store, its read API and the ingest engine still build.
if(TARGET geneatlas_fit AND TARGET geneatlas_image)
  list(APPEND store_sources processor.cpp)
  list(APPEND store_deps geneatlas::fit geneatlas::image)
endif()
geneatlas_add_module(store SOURCES ${store_sources} DEPS ${store_deps})
