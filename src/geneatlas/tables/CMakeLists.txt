geneatlas_add_module(tables
  SOURCES region_table.cpp
  DEPS geneatlas::store geneatlas::subdiv fmt::fmt)
