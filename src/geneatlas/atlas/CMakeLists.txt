geneatlas_add_module(atlas
  SOURCES atlas.cpp subdivided.cpp
  DEPS geneatlas::subdiv nlohmann_json::nlohmann_json)
