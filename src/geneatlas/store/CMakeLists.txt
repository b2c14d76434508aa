find_package(OpenSSL REQUIRED COMPONENTS Crypto)
geneatlas_add_module(store
  SOURCES counts.cpp encoding.cpp hash.cpp sqlite.cpp database.cpp
  DEPS geneatlas::atlas geneatlas::image SQLite::SQLite3 ZLIB::ZLIB OpenSSL::Crypto)
