geneatlas_add_module(subdiv
  SOURCES hierarchy.cpp curves.cpp locate.cpp
  DEPS geneatlas::mesh)
