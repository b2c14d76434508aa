geneatlas_add_module(subdiv
  SOURCES hierarchy.cpp curves.cpp
  DEPS geneatlas::mesh)
