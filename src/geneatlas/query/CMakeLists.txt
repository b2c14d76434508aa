geneatlas_add_module(query
  SOURCES source.cpp memory_source.cpp region.cpp norms.cpp engine.cpp packed_file.cpp store_source.cpp packed_from_store.cpp query_json.cpp query_arguments.cpp
  DEPS geneatlas::atlas geneatlas::store nlohmann_json::nlohmann_json fmt::fmt)
