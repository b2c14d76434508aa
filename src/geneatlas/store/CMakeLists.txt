find_package(OpenSSL REQUIRED COMPONENTS Crypto)
geneatlas_add_module(store
  SOURCES counts.cpp encoding.cpp hash.cpp sqlite.cpp database.cpp progress.cpp ingest.cpp
  DEPS geneatlas::atlas SQLite::SQLite3 ZLIB::ZLIB OpenSSL::Crypto Threads::Threads)
