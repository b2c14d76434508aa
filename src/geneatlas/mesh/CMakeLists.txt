geneatlas_add_module(mesh
  SOURCES quad_mesh.cpp
  DEPS geneatlas::core)
