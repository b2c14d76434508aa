find_package(OpenSSL REQUIRED COMPONENTS Crypto)
geneatlas_add_module(store
  SOURCES counts.cpp encoding.cpp hash.cpp sqlite.cpp database.cpp progress.cpp ingest.cpp processor.cpp recount.cpp
  DEPS geneatlas::fit geneatlas::image SQLite::SQLite3 ZLIB::ZLIB OpenSSL::Crypto Threads::Threads)
